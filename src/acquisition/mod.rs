//! Acquisition: what to try next.

pub mod kg;
