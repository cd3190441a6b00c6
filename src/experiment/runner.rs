//! One optimisation run: an algorithm, a task and a seed, sequential trials until the cost
//! budget is spent, with its recommendation recorded at each point of the cost grid.
//!
//! In process, the run drives the same [`Engine`] the server uses and simulates each trial
//! itself; it is a pure function of (task, algorithm, seed). Trial i of seed s runs in the
//! environment drawn from (s, i) for every algorithm (common random numbers: the algorithms
//! differ by their choices, not by their luck with ξ). Through a server, the BESD arm creates
//! a study, lets local `besd worker` processes run it, and then replays the server's history
//! in an engine of the same spec to find the recommendation at each grid point.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use super::plan::{GridRecorder, Plan};
use super::{Algorithm, ExperimentError, ServerArm};
use crate::engine::{Engine, EngineError, Observation, Trial, TrialState};
use crate::rl::{simulate_trial, Task};
use crate::space::{Goal, RecommendFrom, StudySpec};
use crate::worker::{self, Client, RetryPolicy};

/// The recommendation at one point of the cost grid.
#[derive(Debug, Clone, PartialEq)]
pub struct RunPoint {
    /// Index into [`Plan::cost_grid`].
    pub grid: usize,
    /// Runs (trials) made by then.
    pub iteration: usize,
    pub theta: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    pub task: Task,
    pub algorithm: Algorithm,
    pub seed: u64,
    /// In grid order; grid points before the first recommendation are absent.
    pub points: Vec<RunPoint>,
    pub trials: usize,
    pub cost: f64,
    /// Wall time of the run (simulations and engine), for the timing report.
    pub elapsed: Duration,
}

/// The study an algorithm runs as: the task's box and budgets, minimise, the paper's initial
/// design of 10 points. Every trial is one simulated run, and BESD's runs to τ_max report the
/// smaller budgets on the way (checkpoints), so its initial design costs what EI's and LCB's
/// does; Hyperband has no initial design of its own. BESD recommends as a new checkpointed
/// study does, among its long runs (docs/acquisition.md).
pub fn study_spec(plan: &Plan, algorithm: Algorithm, seed: u64) -> StudySpec {
    let strategy = algorithm
        .strategy()
        .expect("only the optimisers run studies");
    StudySpec::new(
        plan.task.space(),
        Goal::Minimize,
        strategy,
        plan.initial,
        seed,
        true,
    )
    .expect("the initial design size is valid")
    .with_recommend_from(RecommendFrom::default_for(true))
}

/// The budgets a trial of `algorithm` at τ reports: BESD learns from every budget a run
/// passes; the baselines model τ_max alone (EI, LCB) or compare rungs at their own budget
/// (Hyperband), so they get the trial's budget only.
pub fn reported_budgets(plan: &Plan, algorithm: Algorithm, tau: u64) -> Vec<u64> {
    if algorithm == Algorithm::Besd {
        worker::budgets_up_to(plan.task.budgets(), tau)
    } else {
        vec![tau]
    }
}

/// The seed of trial i of run seed s: the same for every algorithm.
pub fn trial_seed(task: Task, seed: u64, trial: usize) -> u64 {
    let start = 0x5EED_u64 ^ (task as u64).wrapping_mul(0xA24B_AED4_963E_E407);
    crate::seed::chain(start, &[seed, trial as u64])
}

/// The engine's recommendation; none while a model-based algorithm is still in its initial
/// design (as in the paper's figure, whose curves start after it) or before any observation.
fn recommendation(
    engine: &mut Engine,
    plan: &Plan,
    algorithm: Algorithm,
    runs: usize,
) -> Result<Option<Vec<f64>>, EngineError> {
    if algorithm != Algorithm::Hyperband && runs < plan.initial {
        return Ok(None);
    }
    match engine.recommend() {
        Ok(r) => Ok(Some(r.theta)),
        Err(EngineError::NotReady) => Ok(None),
        Err(e) => Err(e),
    }
}

/// Runs `algorithm` on the plan's task in process until its budget is spent.
pub fn run_in_process(
    plan: &Plan,
    algorithm: Algorithm,
    seed: u64,
) -> Result<Run, ExperimentError> {
    let start = Instant::now();
    let mut engine = Engine::new(study_spec(plan, algorithm, seed));
    let budget = plan.budget();
    let mut recorder = GridRecorder::new(plan.cost_grid());
    let mut trials: Vec<Trial> = Vec::new();
    let mut spent = 0.0;
    loop {
        let suggestion = engine
            .suggest(1, &trials)?
            .into_iter()
            .next()
            .ok_or_else(|| ExperimentError::Server("the engine suggested nothing".into()))?;
        let cost = plan.trial_cost(suggestion.tau);
        if spent + cost > budget {
            break;
        }
        recorder.before_run(spent, cost, trials.len(), || {
            recommendation(&mut engine, plan, algorithm, trials.len())
        })?;
        let report = reported_budgets(plan, algorithm, suggestion.tau);
        let checkpoints = simulate_trial(
            plan.task,
            &suggestion.theta,
            &report,
            trial_seed(plan.task, seed, trials.len()),
        )?;
        for c in &checkpoints {
            engine.observe(Observation {
                theta: suggestion.theta.clone(),
                tau: c.tau,
                y: c.y,
                y_var: Some(c.y_var),
                tag: suggestion.tag.clone(),
            })?;
        }
        trials.push(Trial {
            theta: suggestion.theta,
            tau: suggestion.tau,
            tag: suggestion.tag,
            state: TrialState::Complete,
        });
        spent += cost;
    }
    recorder.finish(spent, trials.len(), || {
        recommendation(&mut engine, plan, algorithm, trials.len())
    })?;
    Ok(Run {
        task: plan.task,
        algorithm,
        seed,
        points: points(recorder),
        trials: trials.len(),
        cost: spent,
        elapsed: start.elapsed(),
    })
}

fn points(recorder: GridRecorder) -> Vec<RunPoint> {
    recorder
        .into_points()
        .into_iter()
        .map(|(grid, iteration, theta)| RunPoint {
            grid,
            iteration,
            theta,
        })
        .collect()
}

/// One observation of the server's history, as `GET /studies/{name}/observations` gives it.
#[derive(Debug, Clone, PartialEq)]
pub struct Observed {
    pub trial: Option<i64>,
    pub theta: Vec<f64>,
    pub tau: u64,
    pub y: f64,
    pub y_var: Option<f64>,
}

/// The recommendations a history implies along the cost grid: the observations in order,
/// grouped by trial (a trial costs its largest reported budget — the worker always reports
/// the trial's own — once), fed to an engine of the study's spec.
pub fn replay(
    plan: &Plan,
    spec: StudySpec,
    history: &[Observed],
) -> Result<(Vec<RunPoint>, usize, f64), ExperimentError> {
    let mut engine = Engine::new(spec);
    let mut recorder = GridRecorder::new(plan.cost_grid());
    let mut groups: Vec<(Option<i64>, Vec<&Observed>)> = Vec::new();
    for o in history {
        match groups.iter_mut().find(|g| g.0.is_some() && g.0 == o.trial) {
            Some(g) => g.1.push(o),
            None => groups.push((o.trial, vec![o])),
        }
    }
    let mut spent = 0.0;
    for (i, (_, group)) in groups.iter().enumerate() {
        let tau = group
            .iter()
            .map(|o| o.tau)
            .max()
            .expect("groups are non-empty");
        let cost = plan.trial_cost(tau);
        recorder.before_run(spent, cost, i, || {
            recommendation(&mut engine, plan, Algorithm::Besd, i)
        })?;
        for o in group {
            engine.observe(Observation {
                theta: o.theta.clone(),
                tau: o.tau,
                y: o.y,
                y_var: o.y_var,
                tag: o.trial.map(|t| format!("trial:{t}")),
            })?;
        }
        spent += cost;
    }
    recorder.finish(spent, groups.len(), || {
        recommendation(&mut engine, plan, Algorithm::Besd, groups.len())
    })?;
    Ok((points(recorder), groups.len(), spent))
}

fn parse_history(answer: &Value) -> Result<Vec<Observed>, ExperimentError> {
    let bad = || ExperimentError::Server("malformed observations answer".into());
    answer["observations"]
        .as_array()
        .ok_or_else(bad)?
        .iter()
        .map(|o| {
            Ok(Observed {
                trial: o["trial"].as_i64(),
                theta: o["theta"]
                    .as_array()
                    .and_then(|a| a.iter().map(Value::as_f64).collect())
                    .ok_or_else(bad)?,
                tau: o["tau"].as_u64().ok_or_else(bad)?,
                y: o["y"].as_f64().ok_or_else(bad)?,
                y_var: o["y_var"].as_f64(),
            })
        })
        .collect()
}

/// The BESD arm through HTTP: a fresh study on the server, `arm.workers` local worker
/// processes serving it until its cost reaches the plan's budget, then the history replayed.
/// Worker timing decides the order of trials, so this is not deterministic.
pub fn run_via_server(plan: &Plan, seed: u64, arm: &ServerArm) -> Result<Run, ExperimentError> {
    let start = Instant::now();
    let server = |e: &dyn std::fmt::Display| ExperimentError::Server(e.to_string());
    let client =
        Client::new(&arm.url, arm.token.clone(), RetryPolicy::default()).map_err(|e| server(&e))?;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| server(&e))?;
    let name = format!(
        "experiment-{}-besd-s{seed}-{}-{:08x}",
        plan.task,
        std::process::id(),
        rand::random::<u32>()
    );
    let body = worker::create_study_body(&name, plan.task, "besd", seed);
    runtime
        .block_on(client.post("/studies", &body))
        .map_err(|e| server(&e))?;

    // The server counts cost in its own units, τ per trial (costs = budgets).
    let max_cost = plan.budget() / plan.reps() as f64;
    let mut children = Vec::with_capacity(arm.workers);
    for k in 0..arm.workers {
        let mut cmd = Command::new(&arm.exe);
        cmd.args(["worker", "--server", &arm.url, "--study", &name])
            .args(["--env", plan.task.name()])
            .args(["--max-cost", &max_cost.to_string()])
            .args(["--worker", &format!("{name}-w{k}")])
            .args([
                "--seed",
                &trial_seed(plan.task, seed, 1_000_000 + k).to_string(),
            ])
            .env("RUST_LOG", "warn")
            .stdin(Stdio::null())
            .stdout(Stdio::null());
        if let Some(token) = &arm.token {
            cmd.env("BESD_TOKEN", token);
        }
        children.push(
            cmd.spawn()
                .map_err(|e| server(&format!("starting {} worker: {e}", arm.exe.display())))?,
        );
    }
    let mut failures = Vec::new();
    for (k, mut child) in children.into_iter().enumerate() {
        match child.wait() {
            Ok(status) if status.success() => {}
            Ok(status) => failures.push(format!("worker {k} exited with {status}")),
            Err(e) => failures.push(format!("worker {k}: {e}")),
        }
    }
    if !failures.is_empty() {
        return Err(ExperimentError::Server(failures.join("; ")));
    }

    let answer = runtime
        .block_on(client.get(&format!("/studies/{name}/observations")))
        .map_err(|e| server(&e))?;
    let history = parse_history(&answer)?;
    let (points, trials, cost) = replay(plan, study_spec(plan, Algorithm::Besd, seed), &history)?;
    Ok(Run {
        task: plan.task,
        algorithm: Algorithm::Besd,
        seed,
        points,
        trials,
        cost,
        elapsed: start.elapsed(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_besd_learns_from_checkpoints() {
        let p = Plan::new(Task::Gw10, true);
        assert_eq!(reported_budgets(&p, Algorithm::Besd, 600), vec![200, 600]);
        assert_eq!(reported_budgets(&p, Algorithm::Ei, 1000), vec![1000]);
        assert_eq!(reported_budgets(&p, Algorithm::Hyperband, 200), vec![200]);
    }

    #[test]
    fn trial_seeds_differ_by_trial_seed_and_task_only() {
        let a = trial_seed(Task::Gw10, 1, 0);
        assert_eq!(a, trial_seed(Task::Gw10, 1, 0));
        assert_ne!(a, trial_seed(Task::Gw10, 1, 1));
        assert_ne!(a, trial_seed(Task::Gw10, 2, 0));
        assert_ne!(a, trial_seed(Task::Key, 1, 0));
    }

    #[test]
    fn histories_are_parsed_and_grouped_by_trial() {
        let answer = serde_json::json!({"observations": [
            {"id": 1, "trial": 4, "theta": [1.0, 2.0, 3.0, 4.0], "tau": 200, "y": 3.0, "y_var": 0.1, "created_at": "t"},
            {"id": 2, "trial": 4, "theta": [1.0, 2.0, 3.0, 4.0], "tau": 1000, "y": 2.0, "y_var": null, "created_at": "t"},
            {"id": 3, "trial": 5, "theta": [0.0, 0.0, 0.0, 0.0], "tau": 600, "y": 2.5, "y_var": 0.0, "created_at": "t"},
        ]});
        let h = parse_history(&answer).unwrap();
        assert_eq!(h.len(), 3);
        assert_eq!(h[1].y_var, None);
        assert_eq!(h[2].trial, Some(5));
        assert!(parse_history(&serde_json::json!({"observations": [{"trial": 1}]})).is_err());
    }
}
