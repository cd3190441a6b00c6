//! Scoring (docs/tasks.md): one observation is r replications trained in the same environment ξ,
//! each evaluated greedily at every requested budget on its way to the largest one.
//!
//! Randomness: replication j of a call with seed S trains on a stream derived from (S, j)
//! alone, and its greedy evaluation at budget τ runs on a stream derived from (S, j, τ). So a
//! run to τ_max reports at each smaller budget exactly what a run stopped there would, the
//! result is a function of the seed only, and replications can run on any number of threads
//! (rayon; results are gathered in replication order) without changing a bit of it.

use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::gridworld::Dynamics;
use super::mountain_car::{McAgent, McConfig, McParams};
use super::qlearning::{GridAgent, GridParams, ALPHA0, N0};
use super::shaping::GridShaping;
use super::{Env, RlError, Task};
use crate::seed::{rl_stream as stream, Purpose};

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
    let jobs: Vec<(&Runner, u64)> = (0..reps as u64).map(|j| (&runner, j)).collect();
    let steps = run_all(&jobs, budgets, seed);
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
    let curve = test_set_curve(task, theta, envs, &[task.tau_max()], seed)?;
    Ok(curve[0])
}

/// [`test_set_performance`] at each of `budgets` along the same training runs (a learning
/// curve: Table 1's rows). Each point is what a run stopped there would give, so the point at
/// τ_max is [`test_set_performance`] exactly.
pub fn test_set_curve(
    task: Task,
    theta: Option<&[f64]>,
    envs: &[Env],
    budgets: &[u64],
    seed: u64,
) -> Result<Vec<TestPerformance>, RlError> {
    check_budgets(budgets)?;
    if envs.is_empty() {
        return Err(RlError::EmptyTestSet);
    }
    let runners = envs
        .iter()
        .map(|env| Runner::new(task, env, theta))
        .collect::<Result<Vec<_>, _>>()?;
    let jobs: Vec<(&Runner, u64)> = runners.iter().zip(0..).collect();
    let steps = run_all(&jobs, budgets, seed);
    let n = steps.len() as f64;
    Ok((0..budgets.len())
        .map(|b| TestPerformance {
            steps_mean: steps.iter().map(|s| s[b]).sum::<f64>() / n,
            log_steps_mean: steps.iter().map(|s| s[b].ln()).sum::<f64>() / n,
        })
        .collect())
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

const TRAIN: Purpose = Purpose::Train;
const EVAL: Purpose = Purpose::Evaluate;

/// Grid replications trained together on one thread (see [`GridAgent::train_together`]).
const LOCKSTEP: usize = 4;

/// Greedy steps at each budget of every (runner, replication) job, in job order: groups of
/// [`LOCKSTEP`] jobs in parallel.
fn run_all(jobs: &[(&Runner, u64)], budgets: &[u64], seed: u64) -> Vec<Vec<f64>> {
    jobs.par_chunks(LOCKSTEP)
        .flat_map_iter(|group| run_group(group, budgets, seed))
        .collect()
}

fn run_group(group: &[(&Runner, u64)], budgets: &[u64], seed: u64) -> Vec<Vec<f64>> {
    let grids: Vec<GridAgent> = group
        .iter()
        .filter_map(|(r, _)| match r {
            Runner::Grid(fresh) => Some(fresh.clone()),
            Runner::Car { .. } => None,
        })
        .collect();
    let cars: Vec<McAgent> = group
        .iter()
        .filter_map(|(r, _)| match r {
            Runner::Car { subgoals, params } => Some(McAgent::new(subgoals, *params)),
            Runner::Grid(_) => None,
        })
        .collect();
    let rngs: Vec<_> = group
        .iter()
        .map(|(_, j)| stream(seed, *j, TRAIN, 0))
        .collect();
    let reps: Vec<u64> = group.iter().map(|(_, j)| *j).collect();
    if grids.len() == group.len() {
        lock_step(
            grids,
            rngs,
            &reps,
            budgets,
            seed,
            GridAgent::train_together,
            |a, r| f64::from(a.greedy_steps(r)),
        )
    } else if cars.len() == group.len() {
        lock_step(
            cars,
            rngs,
            &reps,
            budgets,
            seed,
            McAgent::train_together,
            |a, r| a.greedy_steps(r),
        )
    } else {
        group
            .iter()
            .map(|(r, j)| r.replication(budgets, seed, *j))
            .collect()
    }
}

/// Trains `agents` together through the budgets, evaluating each at every one.
fn lock_step<A>(
    mut agents: Vec<A>,
    mut rngs: Vec<Xoshiro256PlusPlus>,
    reps: &[u64],
    budgets: &[u64],
    seed: u64,
    train: impl Fn(&mut [A], &mut [Xoshiro256PlusPlus], u64),
    greedy: impl Fn(&A, &mut Xoshiro256PlusPlus) -> f64,
) -> Vec<Vec<f64>> {
    let mut out = vec![Vec::with_capacity(budgets.len()); agents.len()];
    let mut done = 0;
    for &tau in budgets {
        train(&mut agents, &mut rngs, tau - done);
        done = tau;
        for ((agent, &j), o) in agents.iter().zip(reps).zip(&mut out) {
            o.push(greedy(agent, &mut stream(seed, j, EVAL, tau)));
        }
    }
    out
}

/// A fresh Q-learning agent for grid `map` of `task` with wind `wind` and subgoals `theta`
/// (empty: the plain agent).
pub fn grid_agent(task: Task, map: usize, wind: f64, theta: &[f64]) -> Result<GridAgent, RlError> {
    let dynamics = Dynamics::new(&task.map(map)?);
    let shaping = GridShaping::new(theta, dynamics.n, |e| {
        let (r, c, _) = dynamics.position(e);
        (r, c)
    });
    let params = GridParams {
        gamma: task.gamma() as f32,
        wind,
        episode_cap: task.episode_cap(),
        alpha0: ALPHA0,
        n0: N0,
    };
    Ok(GridAgent::new(&dynamics, &shaping, params))
}

/// The mountain-car learner's settings in the environment (start x, noise) of `task`.
pub fn car_params(task: Task, start_x: f64, noise: f64) -> McParams {
    McParams {
        start_x,
        noise,
        episode_cap: task.episode_cap(),
        tau_max: task.tau_max(),
        config: McConfig::default(),
    }
}

/// Everything one environment and design need, built once and shared by the replications.
enum Runner<'a> {
    /// A fresh agent, cloned by each replication.
    Grid(GridAgent),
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
            Env::Grid { map, wind } => Runner::Grid(grid_agent(task, map, wind, theta)?),
            Env::MountainCar { start_x, noise } => Runner::Car {
                subgoals: theta,
                params: car_params(task, start_x, noise),
            },
        })
    }

    /// Greedy steps of replication `rep` at each budget, trained alone (the reference that
    /// lock-step training must reproduce).
    fn replication(&self, budgets: &[u64], seed: u64, rep: u64) -> Vec<f64> {
        let mut train = stream(seed, rep, TRAIN, 0);
        let mut done = 0;
        match self {
            Runner::Grid(fresh) => {
                let mut agent = fresh.clone();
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

#[cfg(test)]
mod tests {
    use super::*;

    fn gw10() -> Env {
        Task::Gw10.grid_env(2, 0.01).unwrap()
    }

    fn car() -> Env {
        Env::MountainCar {
            start_x: -0.5,
            noise: 0.005,
        }
    }

    #[test]
    fn summary_is_mean_and_variance_of_the_mean_of_log_steps() {
        let e = std::f64::consts::E;
        let c = summarise(7, &[e, e * e, e * e * e]);
        assert!((c.y - 2.0).abs() < 1e-12);
        // Sample variance of (1, 2, 3) is 1; divided by r = 3.
        assert!((c.y_var - 1.0 / 3.0).abs() < 1e-12);
        assert!((c.steps_mean - (e + e * e + e * e * e) / 3.0).abs() < 1e-12);
        assert_eq!(summarise(7, &[5.0]).y_var, 0.0);
    }

    #[test]
    fn same_seed_same_result_other_seed_other_result() {
        let theta = [1.0, 8.0, 7.0, 3.0];
        let a = score(Task::Gw10, &gw10(), Some(&theta), &[1000], 8, 42).unwrap();
        let b = score(Task::Gw10, &gw10(), Some(&theta), &[1000], 8, 42).unwrap();
        let c = score(Task::Gw10, &gw10(), Some(&theta), &[1000], 8, 43).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn thread_count_does_not_change_the_result() {
        let run = |threads: usize, task: Task, env: Env, theta: &[f64]| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| score(task, &env, Some(theta), task.budgets(), 6, 5).unwrap())
        };
        let theta = [2.0, 7.0, 6.0, 2.0];
        assert_eq!(
            run(1, Task::Gw10, gw10(), &theta),
            run(3, Task::Gw10, gw10(), &theta)
        );
        let mc = [-0.9, 0.2];
        assert_eq!(run(1, Task::Mc, car(), &mc), run(4, Task::Mc, car(), &mc));
    }

    #[test]
    fn checkpoints_equal_separate_runs_stopped_there() {
        let cases: [(Task, Env, Option<&[f64]>); 3] = [
            (Task::Gw10, gw10(), Some(&[1.0, 8.0, 7.0, 3.0])),
            (Task::Key, Task::Key.grid_env(1, 0.0).unwrap(), None),
            (Task::Mc, car(), Some(&[-0.7, 0.1])),
        ];
        for (task, env, theta) in cases {
            let all = score(task, &env, theta, task.budgets(), 4, 11).unwrap();
            assert_eq!(all.len(), 3);
            for (i, &tau) in task.budgets().iter().enumerate() {
                let alone = score(task, &env, theta, &[tau], 4, 11).unwrap();
                assert_eq!(alone[0], all[i], "{task} at {tau}");
            }
        }
    }

    /// docs/tasks.md / paper Fig. 1b: a first subgoal at the first door and a second past the
    /// second door make the GW20 agent much faster than the plain one.
    #[test]
    fn two_subgoals_beat_the_plain_agent_on_gw20() {
        let theta = [8.0, 15.0, 16.0, 12.0];
        let (mut diff, mut var) = (0.0, 0.0);
        let maps = [0, 9, 17];
        for (k, &map) in maps.iter().enumerate() {
            let env = Task::Gw20.grid_env(map, 0.03).unwrap();
            let plain = score(Task::Gw20, &env, None, &[10_000], 20, k as u64).unwrap()[0];
            let sub = score(Task::Gw20, &env, Some(&theta), &[10_000], 20, k as u64).unwrap()[0];
            diff += plain.y - sub.y;
            var += plain.y_var + sub.y_var;
        }
        let z = diff / var.sqrt();
        assert!(
            z > 4.0,
            "subgoals beat the plain agent by only {z:.2} standard errors"
        );
    }

    #[test]
    fn lock_step_training_equals_training_alone() {
        let gw = [2.0, 8.0, 14.0, 12.0];
        let cases: [(Task, Env, Option<&[f64]>); 2] = [
            (Task::Gw20, Task::Gw20.grid_env(6, 0.04).unwrap(), Some(&gw)),
            (Task::Mc, car(), None),
        ];
        for (task, env, theta) in cases {
            let runner = Runner::new(task, &env, theta).unwrap();
            let budgets = [300, 5000, 10_000];
            let jobs: Vec<(&Runner, u64)> = (0..7).map(|j| (&runner, j)).collect();
            let together = run_all(&jobs, &budgets, 8);
            for (j, steps) in together.iter().enumerate() {
                let alone = runner.replication(&budgets, 8, j as u64);
                assert_eq!(*steps, alone, "{task} rep {j}");
            }
            assert!(
                together.iter().any(|s| *s != together[0]),
                "{task}: replications differ"
            );
        }
    }

    /// docs/tasks.md: the plain MC agent must learn within τ_max — most greedy episodes ending
    /// well before the 200-step cap (measured mean ≈ 137 over 300 agents).
    #[test]
    fn plain_mountain_car_agent_learns_within_tau_max() {
        let c = score(Task::Mc, &car(), None, &[1000, 10_000], 30, 1).unwrap();
        assert!(c[0].steps_mean > 185.0, "1000 steps: {}", c[0].steps_mean);
        assert!(
            c[1].steps_mean < 170.0,
            "learnt only to {}",
            c[1].steps_mean
        );
    }

    #[test]
    fn test_set_performance_averages_over_environments() {
        let envs = [gw10(), Task::Gw10.grid_env(0, 0.0).unwrap()];
        let theta = [1.0, 8.0, 7.0, 3.0];
        let p = test_set_performance(Task::Gw10, Some(&theta), &envs, 3).unwrap();
        // Environment k trains and evaluates like replication k of a one-environment score.
        let mut steps = vec![];
        for (k, env) in envs.iter().enumerate() {
            let runner = Runner::new(Task::Gw10, env, Some(&theta)).unwrap();
            steps.push(runner.replication(&[1000], 3, k as u64)[0]);
        }
        assert_eq!(p.steps_mean, (steps[0] + steps[1]) / 2.0);
        assert_eq!(p.log_steps_mean, (steps[0].ln() + steps[1].ln()) / 2.0);
        assert!(matches!(
            test_set_performance(Task::Gw10, None, &[], 0),
            Err(RlError::EmptyTestSet)
        ));
    }

    #[test]
    fn test_set_curve_points_equal_runs_stopped_there() {
        let envs = [gw10(), Task::Gw10.grid_env(3, 0.015).unwrap()];
        let theta = [1.0, 8.0, 7.0, 3.0];
        let budgets: Vec<u64> = (1..=10).map(|k| 100 * k).collect();
        let curve = test_set_curve(Task::Gw10, Some(&theta), &envs, &budgets, 3).unwrap();
        assert_eq!(curve.len(), 10);
        for (b, &tau) in budgets.iter().enumerate() {
            let alone = test_set_curve(Task::Gw10, Some(&theta), &envs, &[tau], 3).unwrap();
            assert_eq!(alone[0], curve[b], "at {tau}");
        }
        let last = test_set_performance(Task::Gw10, Some(&theta), &envs, 3).unwrap();
        assert_eq!(curve[9], last);
        assert!(curve[0].steps_mean > curve[9].steps_mean, "{curve:?}");
        assert_eq!(
            test_set_curve(Task::Gw10, None, &envs, &[5, 5], 3),
            Err(RlError::BadBudgets)
        );
    }

    #[test]
    fn bad_requests_are_refused() {
        let env = gw10();
        let short = [1.0, 2.0];
        assert!(matches!(
            score(Task::Gw10, &env, Some(&short), &[10], 1, 0),
            Err(RlError::Theta(_))
        ));
        let outside = [1.0, 2.0, 3.0, 9.5];
        assert!(matches!(
            score(Task::Gw10, &env, Some(&outside), &[10], 1, 0),
            Err(RlError::Theta(_))
        ));
        let nan = [1.0, f64::NAN, 3.0, 4.0];
        assert!(score(Task::Gw10, &env, Some(&nan), &[10], 1, 0).is_err());
        for budgets in [&[][..], &[0], &[5, 5], &[7, 3]] {
            assert_eq!(
                score(Task::Gw10, &env, None, budgets, 1, 0),
                Err(RlError::BadBudgets)
            );
        }
        assert_eq!(
            score(Task::Gw10, &env, None, &[10], 0, 0),
            Err(RlError::NoReplications)
        );
        assert!(matches!(
            score(
                Task::Gw20,
                &Env::Grid { map: 18, wind: 0.0 },
                None,
                &[10],
                1,
                0
            ),
            Err(RlError::BadMap { .. })
        ));
        assert!(matches!(
            score(Task::Mc, &env, None, &[10], 1, 0),
            Err(RlError::WrongEnv { .. })
        ));
    }
}
