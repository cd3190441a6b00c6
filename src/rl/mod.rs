//! The paper's simulated tasks (docs/tasks.md): GW10, GW20, KEY and mountain car, the
//! subgoal-augmented MDP with potential-based shaping, the Q-learning agents, and scoring.
//!
//! The entry points are [`Task`] (a task family by name: budgets, episode cap, replications,
//! the box Θ, γ, and its distribution of environments [`Env`]), [`score`] (one observation:
//! r replications trained in one environment, reported at every requested budget) and
//! [`test_set_performance`] (a design's mean steps over a fixed list of environments).

pub mod evaluate;
pub mod gridworld;
// Their hot loops index without bounds checks, each index proven in range where it is used.
#[allow(unsafe_code)]
pub mod mountain_car;
#[allow(unsafe_code)]
pub mod qlearning;
pub mod shaping;
pub mod task;
pub mod trial;

pub use evaluate::{score, test_set_curve, test_set_performance, Checkpoint, TestPerformance};
pub use task::{Env, Task};
pub use trial::simulate_trial;

use crate::space::SpecError;

/// Why a simulation request was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RlError {
    #[error("unknown task {0:?}: expected one of gw10, gw20, key, mc")]
    UnknownTask(String),
    #[error("theta: {0}")]
    Theta(#[from] SpecError),
    #[error("map index {index} is out of range: {task} has maps 0..{count}")]
    BadMap {
        task: &'static str,
        index: usize,
        count: usize,
    },
    #[error("wind probability {0} must be a number in [0, 1]")]
    BadWind(f64),
    #[error("{0} is not a grid task: it has no maps and no wind")]
    NotAGrid(&'static str),
    #[error("environment {env:?} does not belong to task {task}")]
    WrongEnv { task: &'static str, env: Env },
    #[error("budgets must be a non-empty, strictly increasing list of positive integers")]
    BadBudgets,
    #[error("the number of replications must be at least 1")]
    NoReplications,
    #[error("the test set of environments is empty")]
    EmptyTestSet,
}
