//! besd — Bayesian exploratory subgoal design as a service.
//!
//! The pure, synchronous core (`space`, `gp`, `acquisition`, `optimize`, `engine`, `rl`) knows
//! nothing of HTTP or SQL; `store` and `server` are a thin shell around it, and `cli` wires the
//! commands of the `besd` binary.

pub mod acquisition;
pub mod cli;
pub mod design;
pub mod engine;
pub mod experiment;
pub mod gp;
pub mod optimize;
pub mod pictures;
pub mod rl;
mod seed;
pub mod server;
pub mod space;
pub mod store;
pub mod telemetry;
pub mod worker;
