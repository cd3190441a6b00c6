//! Acquisition: what to try next.

pub mod hyperband;
pub mod kg;
pub mod random;
