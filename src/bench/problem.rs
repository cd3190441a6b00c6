//! The problems of `besd bench-optimizer`: a space with budgets, what a trial at (θ, τ) reports
//! and costs, and the noise-free regret of a recommendation at τ_max.

use std::fmt;
use std::str::FromStr;

use rand::Rng;
use rand_xoshiro::Xoshiro256PlusPlus;

use super::functions::{self, BOREHOLE_BOX};
use super::BenchError;
use crate::experiment::runner::trial_seed;
use crate::experiment::{testset, Evaluator};
use crate::rl::gridworld::Dynamics;
use crate::rl::{simulate_trial, Env, Task};
use crate::seed::{chain, generator};
use crate::space::{InitialDesign, Param, Space};

/// The budgets of the analytic functions, as in mf_peers.py: fidelity s = τ/100, cost = τ.
const FUNCTION_BUDGETS: [u64; 3] = [10, 30, 100];

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Problem {
    Branin,
    Hartmann6,
    Borehole,
    Demo,
    Gw10,
    Gw20,
    /// `crate::bench::mixed`: a category, an int, a log-scale float and a float.
    Mixed,
}

/// An analytic objective f(x, s), its box and its minimiser at s = 1.
struct Function {
    f: fn(&[f64], f64) -> f64,
    bounds: Vec<(f64, f64)>,
    argmin: &'static [f64],
}

/// One result a trial reports (several for a checkpointed run).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reported {
    pub tau: u64,
    pub y: f64,
    pub y_var: Option<f64>,
}

impl Problem {
    pub const ALL: [Problem; 7] = [
        Problem::Branin,
        Problem::Hartmann6,
        Problem::Borehole,
        Problem::Demo,
        Problem::Gw10,
        Problem::Gw20,
        Problem::Mixed,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Problem::Branin => "branin",
            Problem::Hartmann6 => "hartmann6",
            Problem::Borehole => "borehole",
            Problem::Demo => "demo",
            Problem::Gw10 => "gw10",
            Problem::Gw20 => "gw20",
            Problem::Mixed => "mixed",
        }
    }

    /// The paper's task behind a gridworld problem.
    fn task(self) -> Option<Task> {
        match self {
            Problem::Gw10 => Some(Task::Gw10),
            Problem::Gw20 => Some(Task::Gw20),
            _ => None,
        }
    }

    /// The analytic objective of a function problem.
    fn function(self) -> Option<Function> {
        let function = |f, bounds, argmin| Some(Function { f, bounds, argmin });
        match self {
            Problem::Branin => function(
                functions::branin,
                vec![(-5.0, 10.0), (0.0, 15.0)],
                &functions::BRANIN_ARGMIN,
            ),
            Problem::Hartmann6 => function(
                functions::hartmann6,
                vec![(0.0, 1.0); 6],
                &functions::HARTMANN6_ARGMIN,
            ),
            Problem::Borehole => function(
                functions::borehole,
                BOREHOLE_BOX.to_vec(),
                &functions::BOREHOLE_ARGMIN,
            ),
            Problem::Demo => function(
                functions::demo,
                vec![(0.0, 1.0); 2],
                &functions::DEMO_ARGMIN,
            ),
            Problem::Gw10 | Problem::Gw20 | Problem::Mixed => None,
        }
    }

    /// Θ with the budgets (costs = budgets): README's for the demo, the task's on the grids.
    pub fn space(self) -> Space {
        if let Some(task) = self.task() {
            return task.space();
        }
        if self == Problem::Mixed {
            return crate::bench::mixed::space();
        }
        let function = self.function().expect("every other problem is a function");
        let params = function
            .bounds
            .iter()
            .enumerate()
            .map(|(j, &(low, high))| Param::float(&format!("x{j}"), low, high))
            .collect();
        let budgets = if self == Problem::Demo {
            vec![100, 300, 1000]
        } else {
            FUNCTION_BUDGETS.to_vec()
        };
        Space::new(params, budgets, None).expect("the problem tables are valid")
    }

    /// The initial design a run's study gets: the paper's 10 on the grids (as `besd
    /// experiment`), a new study's default on the functions. The demo too: README's
    /// walkthrough asks for 4 points at every budget, 93 % of this budget before any arm
    /// chooses, which would leave nothing to compare (its own check is the walkthrough's).
    pub fn initial_design(self) -> InitialDesign {
        match self {
            Problem::Gw10 | Problem::Gw20 => crate::experiment::Plan::INITIAL.into(),
            _ => InitialDesign::COST_AWARE,
        }
    }

    /// Whether a run to τ reports every smaller budget on its way (the simulated RL runs, as
    /// in `besd experiment`).
    pub fn checkpoints(self) -> bool {
        self.task().is_some()
    }

    /// What one trial at τ costs: τ on the functions; τ times the task's replications on the
    /// grids, the paper's count (`besd experiment`).
    pub fn trial_cost(self, tau: u64) -> f64 {
        match self.task() {
            Some(task) => tau as f64 * task.replications() as f64,
            None => tau as f64,
        }
    }

    /// The cost budget of one run unless told otherwise: 3000 (30 runs at τ_max) on the
    /// τ ∈ {10, 30, 100} functions as in mf_peers.py; 6000 on the demo, what README's walkthrough
    /// spends; on the grids 60 runs at τ_max, about half the paper's allowance (110 on GW10,
    /// 130 on GW20), so that the whole bench stays within minutes.
    pub fn default_budget(self) -> f64 {
        match self {
            Problem::Branin | Problem::Hartmann6 | Problem::Borehole | Problem::Mixed => 3000.0,
            Problem::Demo => 6000.0,
            Problem::Gw10 | Problem::Gw20 => 60.0 * self.trial_cost(self.space().tau_max()),
        }
    }

    /// Whether `--noise` is added to y: on Branin, Hartmann-6 and the borehole. The demo is
    /// noise-free as in README, and the grids are noisy by simulation.
    pub fn takes_noise(self) -> bool {
        matches!(
            self,
            Problem::Branin | Problem::Hartmann6 | Problem::Borehole
        )
    }

    /// The results of trial `trial` of run `seed` at (θ, τ). `all_budgets`: a checkpointed
    /// run reports each budget it passes (BESD learns from them, the baselines get τ alone, as
    /// in `besd experiment`). The randomness depends on (problem, seed, trial) only, so every
    /// arm meets the same noise at the same trial (common random numbers).
    pub fn evaluate(
        self,
        theta: &[f64],
        tau: u64,
        all_budgets: bool,
        noise: f64,
        seed: u64,
        trial: usize,
    ) -> Result<Vec<Reported>, BenchError> {
        let tau_max = self.space().tau_max();
        if let Some(task) = self.task() {
            let report: Vec<u64> = if all_budgets {
                crate::worker::budgets_up_to(task.budgets(), tau)
            } else {
                vec![tau]
            };
            let checkpoints = simulate_trial(task, theta, &report, trial_seed(task, seed, trial))?;
            return Ok(checkpoints
                .iter()
                .map(|c| Reported {
                    tau: c.tau,
                    y: c.y,
                    y_var: Some(c.y_var),
                })
                .collect());
        }
        if self == Problem::Mixed {
            let y = crate::bench::mixed::score_at(theta, tau);
            return Ok(vec![Reported {
                tau,
                y,
                y_var: None,
            }]);
        }
        let function = self.function().expect("every other problem is a function");
        let mut y = (function.f)(theta, tau as f64 / tau_max as f64);
        if self.takes_noise() {
            let mut rng = generator(chain(NOISE_STREAM ^ self as u64, &[seed, trial as u64]));
            y += noise * standard_normal(&mut rng);
        }
        Ok(vec![Reported {
            tau,
            y,
            y_var: None,
        }])
    }
}

const NOISE_STREAM: u64 = 0xBE4C_0000_0000_0000;

/// One standard normal draw (Box–Muller).
fn standard_normal(rng: &mut Xoshiro256PlusPlus) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Problem {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Problem::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                format!("unknown problem {s:?}: expected one of branin, hartmann6, borehole, demo, gw10, gw20, mixed")
            })
    }
}

/// Scores recommendations of one problem: the noise-free regret at τ_max.
#[derive(Debug)]
pub struct Scorer {
    problem: Problem,
    /// The grids: the quick test set of `besd experiment` and the mean shortest path over it.
    grid: Option<(Evaluator, f64)>,
}

impl Scorer {
    pub fn new(problem: Problem) -> Scorer {
        let grid = problem.task().map(|task| {
            let envs = testset::test_set(task, true);
            let shortest = mean_shortest_path(task, &envs);
            (Evaluator::new(task, envs), shortest)
        });
        Scorer { problem, grid }
    }

    /// f(θ, τ_max) − f* on the functions. On the grids, the experiment's measure — the mean
    /// greedy steps to the goal of agents trained with subgoals θ for τ_max on the test set —
    /// minus the mean shortest path to the goal over the same maps, which no agent can beat
    /// (each step moves at most one cell, with or without wind), so regret ≥ 0 in steps.
    pub fn regret(&self, theta: &[f64]) -> Result<f64, BenchError> {
        if let Some((evaluator, shortest)) = &self.grid {
            return Ok(evaluator.score(Some(theta))?.steps_mean - shortest);
        }
        if self.problem == Problem::Mixed {
            // The mixed problem's score is 0 at its optimum.
            return Ok(crate::bench::mixed::score(theta));
        }
        let function = self
            .problem
            .function()
            .expect("every other problem is a function");
        Ok((function.f)(theta, 1.0) - (function.f)(function.argmin, 1.0))
    }
}

/// The mean over `envs` of the shortest path from start to goal on each grid map.
fn mean_shortest_path(task: Task, envs: &[Env]) -> f64 {
    let lengths: Vec<f64> = envs
        .iter()
        .map(|env| match env {
            Env::Grid { map, .. } => {
                let map = task.map(*map).expect("test maps exist");
                shortest_path(&Dynamics::new(&map)) as f64
            }
            Env::MountainCar { .. } => unreachable!("grid problems have grid test sets"),
        })
        .collect();
    lengths.iter().sum::<f64>() / lengths.len() as f64
}

/// Breadth-first search over the transition table: the fewest moves from start to a goal.
fn shortest_path(d: &Dynamics) -> usize {
    let mut dist = vec![usize::MAX; d.n];
    let mut queue = std::collections::VecDeque::from([d.start as usize]);
    dist[d.start as usize] = 0;
    while let Some(e) = queue.pop_front() {
        if d.goal[e] {
            return dist[e];
        }
        for a in 0..4 {
            let next = d.next[4 * e + a] as usize;
            if dist[next] == usize::MAX {
                dist[next] = dist[e] + 1;
                queue.push_back(next);
            }
        }
    }
    panic!("every map has a reachable goal")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::gridworld::GridMap;

    #[test]
    fn names_round_trip() {
        for p in Problem::ALL {
            assert_eq!(p.name().parse::<Problem>().unwrap(), p);
        }
        assert!("park".parse::<Problem>().is_err());
    }

    #[test]
    fn the_shortest_path_goes_around_walls() {
        // Start (0, 0), goal (0, 2), a wall at (0, 1): down, right, right, up.
        let map = GridMap::parse("2 1 3\n0 0 0\n").unwrap();
        assert_eq!(shortest_path(&Dynamics::new(&map)), 4);
    }

    #[test]
    fn noise_is_common_to_arms_and_has_the_asked_spread() {
        let p = Problem::Branin;
        let draw = |trial| p.evaluate(&[1.0, 2.0], 100, false, 0.5, 7, trial).unwrap()[0].y;
        assert_eq!(draw(3), draw(3));
        let f = functions::branin(&[1.0, 2.0], 1.0);
        let n = 4000;
        let errors: Vec<f64> = (0..n).map(|t| draw(t) - f).collect();
        let mean = errors.iter().sum::<f64>() / n as f64;
        let var = errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        assert!(mean.abs() < 4.0 * 0.5 / (n as f64).sqrt(), "{mean}");
        assert!((var.sqrt() - 0.5).abs() < 0.03, "{}", var.sqrt());
    }

    #[test]
    fn regret_is_zero_at_the_optimum_and_positive_elsewhere() {
        for p in [
            Problem::Branin,
            Problem::Hartmann6,
            Problem::Borehole,
            Problem::Demo,
        ] {
            let s = Scorer::new(p);
            let function = p.function().unwrap();
            assert_eq!(s.regret(function.argmin).unwrap(), 0.0);
            let centre: Vec<f64> = function
                .bounds
                .iter()
                .map(|(lo, hi)| (lo + hi) / 2.0)
                .collect();
            assert!(s.regret(&centre).unwrap() > 0.0);
        }
    }
}
