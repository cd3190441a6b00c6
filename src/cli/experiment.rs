//! `besd experiment`: the paper's Figure 2 and Table 1 (docs/commands.md).

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

use super::CliError;
use crate::experiment::{self, plot::mean_band, Algorithm, Config, ServerArm, Summary};
use crate::rl::Task;

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Task: gw10, gw20, key, mc, or all.
    #[arg(long)]
    env: String,
    /// Comma-separated algorithms among besd, ei, lcb, hyperband, ql.
    #[arg(long, default_value = "besd,ei,lcb,hyperband,ql")]
    algorithms: String,
    /// Runs (seeds 0..M) per algorithm and task [default: 10, or 2 with --quick].
    #[arg(long)]
    seeds: Option<u64>,
    /// Directory for curves.csv, table1.csv, table1_curve.csv and the plots.
    #[arg(long, default_value = "experiment")]
    out: PathBuf,
    /// A reduced run (a tenth of the iterations, a small test set): a smoke test.
    #[arg(long)]
    quick: bool,
    /// Run the BESD arm through this server, with local `besd worker` processes.
    #[arg(long)]
    server: Option<String>,
    /// Worker processes per BESD run through --server.
    #[arg(long, default_value_t = 2)]
    workers: usize,
    /// Only redraw the figures from the curves.csv already in --out (same --env and --quick).
    #[arg(long, conflicts_with = "server")]
    replot: bool,
    /// Bearer token for --server.
    #[arg(long, env = "BESD_TOKEN", hide_env_values = true)]
    token: Option<String>,
}

fn parse_tasks(text: &str) -> Result<Vec<Task>, CliError> {
    if text == "all" {
        return Ok(Task::ALL.to_vec());
    }
    let mut tasks = Vec::new();
    for part in text.split(',') {
        let t: Task = part
            .trim()
            .parse()
            .map_err(|e: crate::rl::RlError| CliError::usage(format!("--env: {e} (or all)")))?;
        if !tasks.contains(&t) {
            tasks.push(t);
        }
    }
    Ok(tasks)
}

fn parse_algorithms(text: &str) -> Result<Vec<Algorithm>, CliError> {
    let mut algorithms = Vec::new();
    for part in text.split(',').map(str::trim) {
        let a: Algorithm = part
            .parse()
            .map_err(|e: String| CliError::usage(format!("--algorithms: {e}")))?;
        if !algorithms.contains(&a) {
            algorithms.push(a);
        }
    }
    Ok(algorithms)
}

pub(crate) fn run(args: Args) -> Result<(), CliError> {
    let tasks = parse_tasks(&args.env)?;
    let algorithms = parse_algorithms(&args.algorithms)?;
    if args.replot {
        let files =
            experiment::replot(&tasks, args.quick, &args.out).map_err(anyhow::Error::from)?;
        println!("redrew {} figures in {}", files.len(), args.out.display());
        return Ok(());
    }
    let seeds = args.seeds.unwrap_or(if args.quick { 2 } else { 10 });
    if seeds == 0 {
        return Err(CliError::usage("--seeds must be at least 1"));
    }
    let server = match args.server {
        None => None,
        Some(url) => {
            if !algorithms.contains(&Algorithm::Besd) {
                return Err(CliError::usage(
                    "--server runs the besd arm, but --algorithms leaves besd out",
                ));
            }
            if args.workers == 0 {
                return Err(CliError::usage("--workers must be at least 1"));
            }
            crate::worker::Client::new(&url, None, Default::default())
                .map_err(|e| CliError::usage(format!("--server: {e}")))?;
            Some(ServerArm {
                url,
                token: args.token,
                workers: args.workers,
                exe: std::env::current_exe().map_err(anyhow::Error::from)?,
            })
        }
    };
    let config = Config {
        tasks,
        algorithms,
        seeds,
        out: args.out,
        quick: args.quick,
        server,
    };
    let start = Instant::now();
    let summary =
        experiment::run(&config, std::io::stderr().is_terminal()).map_err(anyhow::Error::from)?;
    report(&config, &summary, start.elapsed().as_secs_f64());
    Ok(())
}

/// The final recommendations per task and algorithm, and where the time went.
fn report(config: &Config, summary: &Summary, seconds: f64) {
    let task_index = |t: Task| Task::ALL.iter().position(|&u| u == t).unwrap_or(0);
    let mut effort: BTreeMap<(usize, Algorithm), (usize, f64, usize)> = BTreeMap::new();
    for r in &summary.runs {
        let e = effort.entry((task_index(r.task), r.algorithm)).or_default();
        e.0 += r.trials;
        e.1 += r.elapsed.as_secs_f64();
        e.2 += 1;
    }
    let mut finals: BTreeMap<(usize, Algorithm), (Vec<f64>, Vec<f64>)> = BTreeMap::new();
    for row in &summary.table {
        let entry = finals
            .entry((task_index(row.task), row.algorithm))
            .or_default();
        entry.0.push(row.test_steps_mean);
        entry.1.push(row.ratio);
    }
    println!(
        "{:<6} {:<10} {:>6} {:>22} {:>11} {:>11} {:>12} {:>12}",
        "task",
        "algorithm",
        "seeds",
        "final steps (± 2 s.e.)",
        "mean ratio",
        "best ratio",
        "trials/run",
        "s/run"
    );
    for ((task, algorithm), (steps, ratios)) in &finals {
        let (mean, half) = mean_band(steps);
        let best = ratios.iter().cloned().fold(f64::INFINITY, f64::min);
        let (trials, seconds) = match effort.get(&(*task, *algorithm)) {
            Some(&(t, s, n)) => (
                format!("{:.1}", t as f64 / n as f64),
                format!("{:.2}", s / n as f64),
            ),
            None => ("-".into(), "-".into()),
        };
        println!(
            "{:<6} {:<10} {:>6} {:>13.2} ± {:<6.2} {:>11.3} {:>11.3} {:>12} {:>12}",
            Task::ALL[*task].name(),
            algorithm.name(),
            steps.len(),
            mean,
            half,
            ratios.iter().sum::<f64>() / ratios.len() as f64,
            best,
            trials,
            seconds
        );
    }
    let t = &summary.timings;
    println!(
        "{} runs in {:.1} s, {} designs scored on the test sets in {:.1} s, {} Table 1 curves in {:.1} s, outputs in {:.1} s; {:.1} s in all",
        t.runs_made,
        t.runs.as_secs_f64(),
        t.evaluated,
        t.evaluation.as_secs_f64(),
        t.curved,
        t.curves.as_secs_f64(),
        t.outputs.as_secs_f64(),
        seconds
    );
    println!(
        "wrote {} files to {}",
        summary.files.len(),
        config.out.display()
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tasks_and_algorithms_parse_or_name_the_problem() {
        assert_eq!(parse_tasks("all").unwrap(), Task::ALL.to_vec());
        assert_eq!(
            parse_tasks("mc,gw10,mc").unwrap(),
            vec![Task::Mc, Task::Gw10]
        );
        assert!(matches!(parse_tasks("gw30"), Err(CliError::Usage(m)) if m.contains("gw30")));
        assert_eq!(
            parse_algorithms("besd, ql").unwrap(),
            vec![Algorithm::Besd, Algorithm::Ql]
        );
        assert!(matches!(parse_algorithms("besd,bo"), Err(CliError::Usage(m)) if m.contains("bo")));
    }
}
