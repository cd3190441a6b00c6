//! The multi-fidelity Gaussian process of DESIGN §3: the kernel, the posterior and the MAP
//! hyperparameters.

mod block;
pub mod hyper;
pub mod kernel;
mod packed;
pub mod posterior;
