//! `besd bench-optimizer`: the engine, in process (no HTTP, no store), on multi-fidelity test
//! problems with published definitions, every arm (strategy) over several seeds, scored by the
//! noise-free regret of its recommendation at fractions of a cost budget (docs/benchmarks.md).
//!
//! - [`functions`]: the analytic test functions with a fidelity;
//! - [`mixed`]: a mixed space (a category, an int, a log-scale float, a float) with a fidelity;
//! - [`problem`]: a problem's space, trial results, costs and regret;
//! - [`run`]: one run, suggest → evaluate → observe until the budget is spent, the regret of
//!   the recommendation after every trial;
//! - [`report`]: the regret table and the CSV files.

pub mod functions;
pub mod mixed;
pub mod problem;
pub mod report;
pub mod run;

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use rayon::prelude::*;

pub use problem::{Problem, Scorer};
pub use run::{Record, RunResult};

use crate::engine::EngineError;
use crate::gp::fidelity::FidelityKernel;
use crate::rl::RlError;
use crate::space::Strategy;

/// The fractions of the cost budget at which recommendations are scored.
pub const FRACTIONS: [f64; 4] = [0.25, 0.5, 0.75, 1.0];

/// What a run optimises with: a strategy and the engine settings an arm varies.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Arm {
    pub strategy: Strategy,
    /// `None`: what a new study gets from the service ([`NEW_STUDY_FIDELITY_KERNEL`]).
    pub fidelity_kernel: Option<FidelityKernel>,
}

/// The fidelity kernel of a study created without one (POST /studies).
pub const NEW_STUDY_FIDELITY_KERNEL: FidelityKernel = FidelityKernel::Auto;

impl Arm {
    /// The strategy, with `/kernel` when the arm names a fidelity kernel.
    pub fn name(&self) -> String {
        match self.fidelity_kernel {
            None => strategy_name(self.strategy).to_string(),
            Some(k) => format!("{}/{}", strategy_name(self.strategy), kernel_name(k)),
        }
    }

    pub fn fidelity_kernel(&self) -> FidelityKernel {
        self.fidelity_kernel.unwrap_or(NEW_STUDY_FIDELITY_KERNEL)
    }
}

pub const FIDELITY_KERNELS: [FidelityKernel; 5] = [
    FidelityKernel::Linear,
    FidelityKernel::Power,
    FidelityKernel::Quadratic,
    FidelityKernel::Shared,
    FidelityKernel::Auto,
];

pub fn kernel_name(k: FidelityKernel) -> &'static str {
    match k {
        FidelityKernel::Linear => "linear",
        FidelityKernel::Power => "power",
        FidelityKernel::Quadratic => "quadratic",
        FidelityKernel::Shared => "shared",
        FidelityKernel::Auto => "auto",
    }
}

pub fn parse_kernel(s: &str) -> Result<FidelityKernel, String> {
    FIDELITY_KERNELS
        .into_iter()
        .find(|&k| kernel_name(k) == s)
        .ok_or_else(|| {
            let names: Vec<&str> = FIDELITY_KERNELS.into_iter().map(kernel_name).collect();
            format!(
                "unknown fidelity kernel {s:?}: expected one of {}",
                names.join(", ")
            )
        })
}

pub const STRATEGIES: [Strategy; 5] = [
    Strategy::Besd,
    Strategy::Ei,
    Strategy::Lcb,
    Strategy::Hyperband,
    Strategy::Random,
];

pub fn strategy_name(s: Strategy) -> &'static str {
    match s {
        Strategy::Besd => "besd",
        Strategy::Ei => "ei",
        Strategy::Lcb => "lcb",
        Strategy::Hyperband => "hyperband",
        Strategy::Random => "random",
    }
}

pub fn parse_strategy(s: &str) -> Result<Strategy, String> {
    STRATEGIES
        .into_iter()
        .find(|&x| strategy_name(x) == s)
        .ok_or_else(|| {
            format!("unknown strategy {s:?}: expected one of besd, ei, lcb, hyperband, random")
        })
}

#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("engine")]
    Engine(#[from] EngineError),
    #[error("simulation")]
    Rl(#[from] RlError),
    #[error("the engine suggested nothing")]
    NoSuggestion,
}

/// Everything one bench is asked to do.
#[derive(Debug, Clone)]
pub struct Config {
    pub problems: Vec<Problem>,
    pub arms: Vec<Arm>,
    pub seeds: u64,
    /// Cost budget per problem (a problem missing here gets its default).
    pub budgets: BTreeMap<Problem, f64>,
    /// The standard deviation of the Gaussian noise added to y (see [`Problem::takes_noise`]).
    pub noise: f64,
}

impl Config {
    pub fn budget(&self, problem: Problem) -> f64 {
        self.budgets
            .get(&problem)
            .copied()
            .unwrap_or_else(|| problem.default_budget())
    }
}

/// The regret of one run's recommendation at one fraction of its budget (NaN: no
/// recommendation yet).
#[derive(Debug, Clone, PartialEq)]
pub struct RegretRow {
    pub problem: Problem,
    pub arm: String,
    pub seed: u64,
    pub fraction: f64,
    pub cost: f64,
    pub regret: f64,
}

/// One problem's runs, scored.
#[derive(Debug)]
pub struct ProblemResult {
    pub problem: Problem,
    pub budget: f64,
    pub runs: Vec<RunResult>,
    /// In (arm, seed, fraction) order.
    pub regrets: Vec<RegretRow>,
    pub wall: Duration,
}

/// Runs every problem in turn, its arms × seeds in parallel (on the current rayon pool), each
/// recommendation scored as it is made, and reads each run at [`FRACTIONS`] of the budget.
/// Deterministic given the config.
pub fn run(
    config: &Config,
    mut on_problem: impl FnMut(&ProblemResult),
) -> Result<Vec<ProblemResult>, BenchError> {
    let mut out = Vec::new();
    for &problem in &config.problems {
        let start = Instant::now();
        let budget = config.budget(problem);
        let scorer = Scorer::new(problem);
        let jobs: Vec<(&Arm, u64)> = config
            .arms
            .iter()
            .flat_map(|a| (0..config.seeds).map(move |s| (a, s)))
            .collect();
        let scored: Vec<(RunResult, Vec<RegretRow>)> = jobs
            .par_iter()
            .map(|&(arm, seed)| {
                let r = run::run(problem, arm, seed, budget, config.noise, &scorer)?;
                let rows = at_fractions(&r);
                Ok((r, rows))
            })
            .collect::<Result<_, BenchError>>()?;
        let (runs, regrets): (Vec<_>, Vec<_>) = scored.into_iter().unzip();
        let result = ProblemResult {
            problem,
            budget,
            runs,
            regrets: regrets.into_iter().flatten().collect(),
            wall: start.elapsed(),
        };
        on_problem(&result);
        out.push(result);
    }
    Ok(out)
}

fn at_fractions(r: &RunResult) -> Vec<RegretRow> {
    FRACTIONS
        .iter()
        .map(|&fraction| {
            let cost = fraction * r.budget;
            RegretRow {
                problem: r.problem,
                arm: r.arm.name(),
                seed: r.seed,
                fraction,
                cost,
                regret: r.at(cost).map_or(f64::NAN, |record| record.regret),
            }
        })
        .collect()
}
