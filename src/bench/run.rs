//! One bench run: an arm on a problem with a seed, driving the [`Engine`] as the service would
//! (suggest one trial, evaluate it, observe its results) until the next trial would take the
//! cumulative cost past the budget, recording the engine's recommendation and its regret after
//! every trial.

use std::time::{Duration, Instant};

use super::problem::{Problem, Scorer};
use super::{Arm, BenchError};
use crate::engine::{Engine, EngineError, Observation, Phase, Trial, TrialState};
use crate::space::{Goal, RecommendFrom, Strategy, StudySpec};

/// A trial and the engine's recommendation once its results are in.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// The trial's index in the run.
    pub trial: usize,
    pub tau: u64,
    pub phase: Phase,
    /// Cumulative cost after the trial.
    pub cost: f64,
    pub theta: Vec<f64>,
    /// The noise-free regret of `theta` ([`Scorer::regret`]).
    pub regret: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct RunResult {
    pub problem: Problem,
    pub arm: Arm,
    pub seed: u64,
    pub budget: f64,
    /// One per trial, in order.
    pub records: Vec<Record>,
    /// Cost of the trials of the initial design.
    pub initial_cost: f64,
    pub elapsed: Duration,
}

impl RunResult {
    /// The record in force at cumulative cost `cost`: the one after the last trial that fits
    /// (`None` before the first recommendation).
    pub fn at(&self, cost: f64) -> Option<&Record> {
        // A relative slack, so that a fraction of the budget that the trials hit exactly counts.
        let limit = cost * (1.0 + 1e-12);
        self.records.iter().take_while(|r| r.cost <= limit).last()
    }
}

/// The study a run optimises: the problem's space, budgets, initial design and checkpoints,
/// minimised, seeded by the run's seed, with the arm's fidelity kernel.
pub fn study_spec(problem: Problem, arm: &Arm, seed: u64) -> StudySpec {
    StudySpec::new(
        problem.space(),
        Goal::Minimize,
        arm.strategy,
        problem.initial_design(),
        seed,
        problem.checkpoints(),
    )
    .expect("the problem tables are valid")
    .with_fidelity_kernel(arm.fidelity_kernel())
    .with_recommend_from(RecommendFrom::default_for(problem.checkpoints()))
}

pub fn run(
    problem: Problem,
    arm: &Arm,
    seed: u64,
    budget: f64,
    noise: f64,
    scorer: &Scorer,
) -> Result<RunResult, BenchError> {
    let start = Instant::now();
    let mut engine = Engine::new(study_spec(problem, arm, seed));
    let mut trials: Vec<Trial> = Vec::new();
    let mut records = Vec::new();
    let (mut spent, mut initial_cost) = (0.0, 0.0);
    loop {
        let s = engine
            .suggest(1, &trials)?
            .into_iter()
            .next()
            .ok_or(BenchError::NoSuggestion)?;
        let cost = problem.trial_cost(s.tau);
        if spent + cost > budget {
            break;
        }
        let all_budgets = arm.strategy == Strategy::Besd;
        for r in problem.evaluate(&s.theta, s.tau, all_budgets, noise, seed, trials.len())? {
            engine.observe(Observation {
                theta: s.theta.clone(),
                tau: r.tau,
                y: r.y,
                y_var: r.y_var,
                tag: s.tag.clone(),
            })?;
        }
        spent += cost;
        if s.phase == Phase::Initial {
            initial_cost += cost;
        }
        let (tau, phase) = (s.tau, s.phase);
        trials.push(Trial {
            theta: s.theta,
            tau: s.tau,
            tag: s.tag,
            state: TrialState::Complete,
        });
        match engine.recommended_design() {
            Ok(d) => records.push(Record {
                trial: trials.len() - 1,
                tau,
                phase,
                cost: spent,
                regret: scorer.regret(&d.theta)?,
                theta: d.theta,
            }),
            Err(EngineError::NotReady) => {}
            Err(e) => return Err(e.into()),
        }
    }
    Ok(RunResult {
        problem,
        arm: arm.clone(),
        seed,
        budget,
        records,
        initial_cost,
        elapsed: start.elapsed(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::space::Strategy;

    /// Branin's seed 7 at half the default budget, a history on which `auto`'s quadratic fit
    /// once correlated the short runs negatively with τ_max and recommended the corner (10, 15),
    /// 145 above the minimum, from its short runs alone (BENCHMARKS.md, 2026-12-22).
    #[test]
    fn auto_does_not_recommend_from_budgets_that_disagree() {
        let arm = Arm {
            strategy: Strategy::Besd,
            fidelity_kernel: None,
        };
        let problem = Problem::Branin;
        let r = run(problem, &arm, 7, 1500.0, 0.05, &Scorer::new(problem)).unwrap();
        let last = r.records.last().unwrap();
        assert!(last.regret < 20.0, "{last:?}");
    }
}
