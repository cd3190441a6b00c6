//! Acquisition functions and the recommendation.

pub mod ei;
pub mod lcb;
pub mod recommend;
