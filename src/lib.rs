//! besd — Bayesian exploratory subgoal design as a service.
//!
//! The pure, synchronous core (`space`, `gp`, `acquisition`, `optimize`, `engine`, `trial`, `rl`) knows
//! nothing of HTTP or SQL. `service` is the application layer over it and `store` (SQL only);
//! `server` turns HTTP requests into service calls, and `cli` wires the commands of the
//! `besd` binary.

pub mod acquisition;
pub mod bench;
pub mod cli;
pub mod design;
pub mod engine;
pub mod error_code;
pub mod experiment;
pub mod gp;
pub mod optimize;
pub mod pictures;
pub mod rl;
mod seed;
pub mod server;
pub mod service;
pub mod space;
pub mod store;
pub mod telemetry;
pub mod trial;
pub mod worker;
