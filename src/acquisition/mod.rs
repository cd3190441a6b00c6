//! Acquisition: what to try next, and the recommendation.

pub mod besd;
pub mod ei;
pub mod hyperband;
pub mod kg;
pub mod lcb;
pub(crate) mod prime_block;
pub mod random;
pub mod recommend;
