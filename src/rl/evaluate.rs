//! Scoring (DESIGN §5): one observation is r replications trained in the same environment ξ,
//! each evaluated greedily at every requested budget on its way to the largest one.
//!
//! Randomness: replication j of a call with seed S trains on a stream derived from (S, j)
//! alone, and its greedy evaluation at budget τ runs on a stream derived from (S, j, τ). So a
//! run to τ_max reports at each smaller budget exactly what a run stopped there would, the
//! result is a function of the seed only, and replications can run on any number of threads
//! (rayon; results are gathered in replication order) without changing a bit of it.

use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::gridworld::Dynamics;
use super::mountain_car::{McAgent, McConfig, McParams};
use super::qlearning::{GridAgent, GridParams};
use super::shaping::GridShaping;
use super::{Env, RlError, Task};

/// The score of one observation at one budget.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    pub tau: u64,
    /// Mean over replications of ln(steps) — the quantity to minimise.
    pub y: f64,
    /// The variance of `y`: the sample variance of ln(steps) (n − 1 denominator) divided by r;
    /// 0 with a single replication, where it cannot be estimated.
    pub y_var: f64,
    /// Mean over replications of the greedy episode length.
    pub steps_mean: f64,
}

/// A design's performance over a fixed list of environments, after τ_max interactions each.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TestPerformance {
    pub steps_mean: f64,
    pub log_steps_mean: f64,
}

/// Trains `reps` agents in `env` with subgoals `theta` (`None`: the plain agent) up to the
/// last of `budgets` and scores them at every budget. `budgets` must be strictly increasing
/// and positive; they need not be the task's own.
pub fn score(
    task: Task,
    env: &Env,
    theta: Option<&[f64]>,
    budgets: &[u64],
    reps: usize,
    seed: u64,
) -> Result<Vec<Checkpoint>, RlError> {
    check_budgets(budgets)?;
    if reps == 0 {
        return Err(RlError::NoReplications);
    }
    let runner = Runner::new(task, env, theta)?;
    let steps: Vec<Vec<f64>> = (0..reps as u64)
        .into_par_iter()
        .map(|j| runner.replication(budgets, seed, j))
        .collect();
    Ok(budgets
        .iter()
        .enumerate()
        .map(|(b, &tau)| {
            let per_rep: Vec<f64> = steps.iter().map(|s| s[b]).collect();
            summarise(tau, &per_rep)
        })
        .collect())
}

/// Trains one agent per environment in `envs` (environment k on the streams of replication k)
/// for τ_max and returns the mean greedy steps and mean ln(steps) over them: the experiment's
/// test-set measure (Table 1 is a ratio of `steps_mean`s).
pub fn test_set_performance(
    task: Task,
    theta: Option<&[f64]>,
    envs: &[Env],
    seed: u64,
) -> Result<TestPerformance, RlError> {
    if envs.is_empty() {
        return Err(RlError::EmptyTestSet);
    }
    let runners = envs
        .iter()
        .map(|env| Runner::new(task, env, theta))
        .collect::<Result<Vec<_>, _>>()?;
    let budgets = [task.tau_max()];
    let steps: Vec<f64> = runners
        .par_iter()
        .enumerate()
        .map(|(k, r)| r.replication(&budgets, seed, k as u64)[0])
        .collect();
    let n = steps.len() as f64;
    Ok(TestPerformance {
        steps_mean: steps.iter().sum::<f64>() / n,
        log_steps_mean: steps.iter().map(|s| s.ln()).sum::<f64>() / n,
    })
}

fn check_budgets(budgets: &[u64]) -> Result<(), RlError> {
    if budgets.is_empty() || budgets[0] == 0 || budgets.windows(2).any(|w| w[0] >= w[1]) {
        return Err(RlError::BadBudgets);
    }
    Ok(())
}

fn summarise(tau: u64, steps: &[f64]) -> Checkpoint {
    let r = steps.len() as f64;
    let logs: Vec<f64> = steps.iter().map(|s| s.ln()).collect();
    let y = logs.iter().sum::<f64>() / r;
    let y_var = if steps.len() > 1 {
        logs.iter().map(|l| (l - y) * (l - y)).sum::<f64>() / (r - 1.0) / r
    } else {
        0.0
    };
    Checkpoint {
        tau,
        y,
        y_var,
        steps_mean: steps.iter().sum::<f64>() / r,
    }
}

/// SplitMix64's finaliser: a bijective mix, so distinct inputs give distinct seeds.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

const TRAIN: u64 = 1;
const EVAL: u64 = 2;

/// The random stream for (seed, replication, purpose, detail).
pub(crate) fn stream(seed: u64, rep: u64, purpose: u64, detail: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(mix(mix(mix(mix(seed) ^ rep) ^ purpose) ^ detail))
}

/// Everything one environment and design need, built once and shared by the replications.
enum Runner<'a> {
    Grid {
        dynamics: Dynamics,
        shaping: GridShaping,
        params: GridParams,
    },
    Car {
        subgoals: &'a [f64],
        params: McParams,
    },
}

impl<'a> Runner<'a> {
    fn new(task: Task, env: &Env, theta: Option<&'a [f64]>) -> Result<Self, RlError> {
        task.check_env(env)?;
        if let Some(theta) = theta {
            task.space().check_theta(theta)?;
        }
        let theta = theta.unwrap_or(&[]);
        Ok(match *env {
            Env::Grid { map, wind } => {
                let dynamics = Dynamics::new(&task.map(map)?);
                let shaping = GridShaping::new(theta, dynamics.n, |e| {
                    let (r, c, _) = dynamics.position(e);
                    (r, c)
                });
                Runner::Grid {
                    dynamics,
                    shaping,
                    params: GridParams {
                        gamma: task.gamma() as f32,
                        wind,
                        episode_cap: task.episode_cap(),
                    },
                }
            }
            Env::MountainCar { start_x, noise } => Runner::Car {
                subgoals: theta,
                params: McParams {
                    start_x,
                    noise,
                    episode_cap: task.episode_cap(),
                    tau_max: task.tau_max(),
                    config: McConfig::default(),
                },
            },
        })
    }

    /// Greedy steps of replication `rep` at each budget.
    fn replication(&self, budgets: &[u64], seed: u64, rep: u64) -> Vec<f64> {
        let mut train = stream(seed, rep, TRAIN, 0);
        let mut done = 0;
        match self {
            Runner::Grid {
                dynamics,
                shaping,
                params,
            } => {
                let mut agent = GridAgent::new(dynamics, shaping, *params);
                budgets
                    .iter()
                    .map(|&tau| {
                        agent.train(tau - done, &mut train);
                        done = tau;
                        f64::from(agent.greedy_steps(&mut stream(seed, rep, EVAL, tau)))
                    })
                    .collect()
            }
            Runner::Car { subgoals, params } => {
                let mut agent = McAgent::new(subgoals, *params);
                budgets
                    .iter()
                    .map(|&tau| {
                        agent.train(tau - done, &mut train);
                        done = tau;
                        agent.greedy_steps(&mut stream(seed, rep, EVAL, tau))
                    })
                    .collect()
            }
        }
    }
}
