//! The multi-fidelity Gaussian process of docs/model.md: the kernel, the posterior and the MAP
//! hyperparameters.

mod block;
pub mod fidelity;
pub mod hyper;
pub mod kernel;
mod packed;
pub mod posterior;
