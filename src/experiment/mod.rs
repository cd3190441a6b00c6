//! The paper's experiment (Figure 2 and Table 1): every algorithm optimises the subgoals of a
//! task under the same cost budget, its recommendation is scored on a fixed test set of
//! environments at points of a cost grid shared by all algorithms and seeds, and the curves,
//! the table and the plots are written to a directory.
//!
//! - [`plan`]: what one run of one task is allowed (budget, cost grid, initial design);
//! - [`runner`]: one optimisation run through the [`crate::engine::Engine`], in process or
//!   through the HTTP server with local worker processes;
//! - [`testset`]: the fixed test environments and the θ → score cache;
//! - [`table1_curve`]: Table 1 as a learning curve of each run's final recommendation;
//! - [`csv`], [`plot`] and [`table1_plot`]: the outputs.

pub mod csv;
pub mod plan;
pub mod plot;
pub mod runner;
pub mod table1_curve;
pub mod table1_plot;
pub mod testset;

use std::collections::HashSet;
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use rayon::prelude::*;

use crate::engine::EngineError;
use crate::rl::{RlError, Task, TestPerformance};
use crate::space::Strategy;

pub use csv::{CurveRow, TableRow};
pub use plan::Plan;
pub use runner::{Run, RunPoint};
pub use testset::Evaluator;

/// An algorithm of Figure 2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Algorithm {
    Besd,
    Ei,
    Lcb,
    Hyperband,
    /// The plain Q-learning agent, no subgoals: a level line.
    Ql,
}

impl Algorithm {
    pub const ALL: [Algorithm; 5] = [
        Algorithm::Besd,
        Algorithm::Ei,
        Algorithm::Lcb,
        Algorithm::Hyperband,
        Algorithm::Ql,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Besd => "besd",
            Algorithm::Ei => "ei",
            Algorithm::Lcb => "lcb",
            Algorithm::Hyperband => "hyperband",
            Algorithm::Ql => "ql",
        }
    }

    /// The engine strategy that runs it (none for the plain agent).
    pub fn strategy(self) -> Option<Strategy> {
        match self {
            Algorithm::Besd => Some(Strategy::Besd),
            Algorithm::Ei => Some(Strategy::Ei),
            Algorithm::Lcb => Some(Strategy::Lcb),
            Algorithm::Hyperband => Some(Strategy::Hyperband),
            Algorithm::Ql => None,
        }
    }
}

impl fmt::Display for Algorithm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Algorithm {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Algorithm::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| {
                format!("unknown algorithm {s:?}: expected one of besd, ei, lcb, hyperband, ql")
            })
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    // The sources are printed after these by the error chain (`{:#}`).
    #[error("engine")]
    Engine(#[from] EngineError),
    #[error("simulation")]
    Rl(#[from] RlError),
    #[error("{path}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("plotting {path}: {message}")]
    Plot { path: PathBuf, message: String },
    #[error("through the server: {0}")]
    Server(String),
}

impl ExperimentError {
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        ExperimentError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Everything `besd experiment` was asked to do.
#[derive(Debug, Clone)]
pub struct Config {
    pub tasks: Vec<Task>,
    pub algorithms: Vec<Algorithm>,
    pub seeds: u64,
    pub out: PathBuf,
    pub quick: bool,
    /// Run the BESD arm through this server with local worker processes.
    pub server: Option<ServerArm>,
}

#[derive(Debug, Clone)]
pub struct ServerArm {
    pub url: String,
    pub token: Option<String>,
    /// Worker processes per run.
    pub workers: usize,
    /// The `besd` binary that runs `besd worker`.
    pub exe: PathBuf,
}

/// What the experiment measured and wrote.
#[derive(Debug, Clone)]
pub struct Summary {
    /// Every optimisation run, with its trials, cost and time.
    pub runs: Vec<Run>,
    pub curves: Vec<CurveRow>,
    pub table: Vec<TableRow>,
    pub table1_curve: Vec<table1_curve::CheckpointRow>,
    pub files: Vec<PathBuf>,
    pub timings: Timings,
}

#[derive(Debug, Clone, Default)]
pub struct Timings {
    pub runs: Duration,
    pub evaluation: Duration,
    /// Table 1's learning curves (final recommendations and the plain agent retrained).
    pub curves: Duration,
    pub outputs: Duration,
    /// Distinct designs scored on a test set, over all tasks.
    pub evaluated: usize,
    /// Distinct designs whose Table 1 curve was computed, over all tasks.
    pub curved: usize,
    pub runs_made: usize,
}

/// Redraws the figures of `tasks` from the `curves.csv` in `out` (nothing is rerun).
pub fn replot(tasks: &[Task], quick: bool, out: &Path) -> Result<Vec<PathBuf>, ExperimentError> {
    let curves = csv::read_curves(&out.join("curves.csv"))?;
    let mut files = Vec::new();
    for &task in tasks {
        let figure = plot::Figure::from_rows(&Plan::new(task, quick), &curves);
        for ext in ["svg", "png"] {
            let path = out.join(format!("{task}.{ext}"));
            figure.render(&path)?;
            files.push(path);
        }
    }
    Ok(files)
}

/// Runs the experiment and writes its files; `progress` shows bars on a terminal.
pub fn run(config: &Config, progress: bool) -> Result<Summary, ExperimentError> {
    std::fs::create_dir_all(&config.out).map_err(|e| ExperimentError::io(&config.out, e))?;
    let bars = Bars::new(progress);
    let mut timings = Timings::default();

    let plans: Vec<Plan> = config
        .tasks
        .iter()
        .map(|&t| Plan::new(t, config.quick))
        .collect();
    let jobs: Vec<(&Plan, Algorithm, u64)> = plans
        .iter()
        .flat_map(|p| {
            config
                .algorithms
                .iter()
                .filter(|a| a.strategy().is_some())
                .flat_map(move |&a| (0..config.seeds).map(move |s| (p, a, s)))
        })
        .collect();

    let start = Instant::now();
    let runs_bar = bars.bar(jobs.len(), "optimisation runs");
    let via_server = |a: Algorithm| a == Algorithm::Besd && config.server.is_some();
    // The server arm spawns its own worker processes: run it first, one run at a time.
    let mut runs: Vec<Run> = Vec::with_capacity(jobs.len());
    for &(plan, _, seed) in jobs.iter().filter(|j| via_server(j.1)) {
        let arm = config.server.as_ref().expect("via_server checks it");
        runs.push(runner::run_via_server(plan, seed, arm)?);
        runs_bar.inc(1);
    }
    let local: Vec<Run> = jobs
        .par_iter()
        .filter(|j| !via_server(j.1))
        .map(|&(plan, algorithm, seed)| {
            let run = runner::run_in_process(plan, algorithm, seed);
            runs_bar.inc(1);
            run
        })
        .collect::<Result<_, _>>()?;
    runs.extend(local);
    runs_bar.finish_and_clear();
    timings.runs = start.elapsed();
    timings.runs_made = runs.len();

    let start = Instant::now();
    let evaluators: Vec<Evaluator> = plans
        .iter()
        .map(|p| Evaluator::new(p.task, testset::test_set(p.task, config.quick)))
        .collect();
    let evaluator = |task: Task| {
        evaluators
            .iter()
            .find(|e| e.task() == task)
            .expect("one evaluator per task")
    };
    // Every distinct design once (the plain agent too: Table 1 divides by it), all tasks
    // together, so the cores stay busy.
    let mut wanted: Vec<(Task, Option<Vec<f64>>)> = plans.iter().map(|p| (p.task, None)).collect();
    let mut seen = HashSet::new();
    for r in &runs {
        for point in &r.points {
            if seen.insert((r.task, testset::key(&point.theta))) {
                wanted.push((r.task, Some(point.theta.clone())));
            }
        }
    }
    let eval_bar = bars.bar(wanted.len(), "test-set evaluations");
    let done = AtomicUsize::new(0);
    wanted
        .par_iter()
        .map(|(task, theta)| {
            evaluator(*task).score(theta.as_deref())?;
            done.fetch_add(1, Ordering::Relaxed);
            eval_bar.inc(1);
            Ok(())
        })
        .collect::<Result<Vec<()>, ExperimentError>>()?;
    eval_bar.finish_and_clear();
    timings.evaluation = start.elapsed();
    timings.evaluated = done.into_inner();

    // Table 1's curves: every run's final recommendation once, and the plain agent.
    let start = Instant::now();
    let mut finals: Vec<(Task, Option<Vec<f64>>)> = plans.iter().map(|p| (p.task, None)).collect();
    let mut seen = HashSet::new();
    for r in &runs {
        if let Some(last) = r.points.last() {
            if seen.insert((r.task, testset::key(&last.theta))) {
                finals.push((r.task, Some(last.theta.clone())));
            }
        }
    }
    let curve_bar = bars.bar(finals.len(), "Table 1 curves");
    finals
        .par_iter()
        .map(|(task, theta)| {
            evaluator(*task).curve(theta.as_deref())?;
            curve_bar.inc(1);
            Ok(())
        })
        .collect::<Result<Vec<()>, ExperimentError>>()?;
    curve_bar.finish_and_clear();
    timings.curves = start.elapsed();
    timings.curved = finals.len();

    let start = Instant::now();
    let mut curves = Vec::new();
    let mut table = Vec::new();
    let mut table1 = Vec::new();
    for plan in &plans {
        let ev = evaluator(plan.task);
        let plain = ev.score(None)?;
        let task_runs: Vec<&Run> = runs.iter().filter(|r| r.task == plan.task).collect();
        curves.extend(curve_rows(plan, &task_runs, ev, plain, config)?);
        table.extend(table_rows(plan, &task_runs, ev, plain, config)?);
        table1.extend(table1_curve::rows(plan.task, &task_runs, ev)?);
    }
    curves.sort_by_key(CurveRow::order_key);
    table.sort_by_key(TableRow::order_key);

    let mut files = Vec::new();
    let path = config.out.join("curves.csv");
    csv::write_curves(&path, &curves)?;
    files.push(path);
    let path = config.out.join("table1.csv");
    csv::write_table(&path, &table)?;
    files.push(path);
    let path = config.out.join("table1_curve.csv");
    csv::write_table1_curve(&path, &table1)?;
    files.push(path);
    for plan in &plans {
        let figure = plot::Figure::from_rows(plan, &curves);
        for ext in ["svg", "png"] {
            let path = config.out.join(format!("{}.{ext}", plan.task));
            figure.render(&path)?;
            files.push(path);
        }
        let figure = table1_plot::Table1Figure::new(plan.task, &table1);
        for ext in ["svg", "png"] {
            let path = config.out.join(format!("{}_table1.{ext}", plan.task));
            plot::render(&figure, &path)?;
            files.push(path);
        }
    }
    timings.outputs = start.elapsed();
    Ok(Summary {
        runs,
        curves,
        table,
        table1_curve: table1,
        files,
        timings,
    })
}

/// One row per run and grid point with a recommendation, plus the plain agent's level.
fn curve_rows(
    plan: &Plan,
    runs: &[&Run],
    ev: &Evaluator,
    plain: TestPerformance,
    config: &Config,
) -> Result<Vec<CurveRow>, ExperimentError> {
    let grid = plan.cost_grid();
    let mut rows = Vec::new();
    for r in runs {
        for p in &r.points {
            let perf = ev.score(Some(&p.theta))?;
            rows.push(CurveRow {
                task: plan.task,
                algorithm: r.algorithm,
                seed: r.seed,
                iteration: p.iteration,
                cumulative_cost: grid[p.grid],
                theta: Some(p.theta.clone()),
                test_steps_mean: perf.steps_mean,
                test_log_steps_mean: perf.log_steps_mean,
            });
        }
    }
    if config.algorithms.contains(&Algorithm::Ql) {
        // The plain agent spends nothing on design: the same level at every cost.
        for &cost in &grid {
            rows.push(CurveRow {
                task: plan.task,
                algorithm: Algorithm::Ql,
                seed: 0,
                iteration: 0,
                cumulative_cost: cost,
                theta: None,
                test_steps_mean: plain.steps_mean,
                test_log_steps_mean: plain.log_steps_mean,
            });
        }
    }
    Ok(rows)
}

/// Table 1: each run's final recommendation against the plain agent.
fn table_rows(
    plan: &Plan,
    runs: &[&Run],
    ev: &Evaluator,
    plain: TestPerformance,
    config: &Config,
) -> Result<Vec<TableRow>, ExperimentError> {
    let mut rows = Vec::new();
    for r in runs {
        if let Some(last) = r.points.last() {
            let perf = ev.score(Some(&last.theta))?;
            rows.push(TableRow {
                task: plan.task,
                algorithm: r.algorithm,
                seed: r.seed,
                theta: Some(last.theta.clone()),
                test_steps_mean: perf.steps_mean,
                ratio: perf.steps_mean / plain.steps_mean,
            });
        }
    }
    if config.algorithms.contains(&Algorithm::Ql) {
        rows.push(TableRow {
            task: plan.task,
            algorithm: Algorithm::Ql,
            seed: 0,
            theta: None,
            test_steps_mean: plain.steps_mean,
            ratio: 1.0,
        });
    }
    Ok(rows)
}

/// Progress bars on a terminal; hidden ones (which cost nothing) elsewhere.
struct Bars {
    multi: Option<MultiProgress>,
}

impl Bars {
    fn new(show: bool) -> Self {
        Bars {
            multi: show.then(MultiProgress::new),
        }
    }

    fn bar(&self, len: usize, what: &'static str) -> ProgressBar {
        let Some(multi) = &self.multi else {
            return ProgressBar::hidden();
        };
        let style = ProgressStyle::with_template(
            "{msg:>22} [{bar:40}] {pos}/{len} ({elapsed_precise}, eta {eta})",
        )
        .expect("a valid template")
        .progress_chars("=> ");
        multi.add(
            ProgressBar::new(len as u64)
                .with_style(style)
                .with_message(what),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn algorithm_names_round_trip() {
        for a in Algorithm::ALL {
            assert_eq!(a.name().parse::<Algorithm>().unwrap(), a);
        }
        assert!("bo".parse::<Algorithm>().unwrap_err().contains("unknown"));
        assert_eq!(Algorithm::Ql.strategy(), None);
    }
}
