//! `besd bench-exec`: how far one server goes with many exec workers (issue 15, item 4).
//! Starts `besd serve` on a fresh database (a child process, as `bench-load` does) and
//! `--workers` concurrent `besd run` processes on loopback, each running a tiny command
//! (`echo {x}`) for `--trials` trials, then checks what the server holds: every trial
//! complete with exactly one observation whose y is its own θ₁ (nothing lost, duplicated or
//! crossed), and no 5xx answer in the server's metrics. Prints a Markdown table with the
//! suggest latencies the workers measured and the throughput.
//!
//! Not part of `cargo test`: it is bounded (at most 1024 workers × 100 trials, and
//! `--limit` seconds) but takes the whole machine while it runs.

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use anyhow::{ensure, Context};
use clap::Args;
use serde_json::{json, Value};

use super::bench_load::Server;
use super::CliError;

#[derive(Debug, Args)]
pub struct BenchExecArgs {
    /// Concurrent `besd run` processes (1–1024).
    #[arg(long, default_value_t = 256)]
    pub workers: usize,
    /// Trials each worker runs (1–100).
    #[arg(long, default_value_t = 4)]
    pub trials: usize,
    /// The study's strategy; the default, random, keeps the model's fit out of the measure
    /// (`besd bench-load` times model suggestions).
    #[arg(long, default_value = "random")]
    pub strategy: String,
    /// Give up after this many seconds.
    #[arg(long, default_value_t = 600)]
    pub limit: u64,
    /// Directory for the scratch database and the workers' logs (default: the system's
    /// temporary directory).
    #[arg(long)]
    pub dir: Option<PathBuf>,
}

const STUDY: &str = "bench-exec";

pub(crate) fn run(args: BenchExecArgs) -> Result<(), CliError> {
    if !(1..=1024).contains(&args.workers) || !(1..=100).contains(&args.trials) {
        return Err(CliError::usage(
            "--workers must be 1 to 1024 and --trials 1 to 100",
        ));
    }
    let dir = args.dir.clone().unwrap_or_else(std::env::temp_dir);
    let scratch = dir.join(format!("besd-bench-exec-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)
        .with_context(|| format!("cannot create {}", scratch.display()))?;
    let runtime = tokio::runtime::Runtime::new().context("cannot start the async runtime")?;
    let result = runtime.block_on(bench(&args, &scratch));
    if result.is_ok() {
        let _ = std::fs::remove_dir_all(&scratch);
    } else {
        eprintln!("logs kept in {}", scratch.display());
    }
    result.map_err(CliError::Other)
}

async fn bench(args: &BenchExecArgs, scratch: &Path) -> anyhow::Result<()> {
    let server = Server::start(scratch, 0).await?;
    let spec = scratch.join("study.json");
    std::fs::write(
        &spec,
        json!({
            "space": [{"name": "x", "low": 0.0, "high": 1.0}, {"name": "z", "low": -1.0, "high": 1.0}],
            "budgets": [1, 2, 4],
            "goal": "minimize",
            "strategy": args.strategy,
        })
        .to_string(),
    )?;
    let deadline = Instant::now() + Duration::from_secs(args.limit);
    let started = Instant::now();
    let mut workers = Vec::with_capacity(args.workers);
    for i in 0..args.workers {
        let log = std::fs::File::create(scratch.join(format!("w{i}.log")))?;
        let child = tokio::process::Command::new(std::env::current_exe()?)
            .arg("run")
            .args(["--server", &server.base, "--study", STUDY])
            .arg("--spec")
            .arg(&spec)
            .args(["--max-trials", &args.trials.to_string()])
            .args(["--max-failures", "1", "--worker", &format!("w{i}")])
            .args(["--", "echo", "{x}"])
            .env_remove("BESD_TOKEN")
            .env("NO_COLOR", "1")
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(log)
            .kill_on_drop(true)
            .spawn()
            .context("cannot start besd run")?;
        workers.push(child);
    }
    let mut failed = Vec::new();
    for (i, mut w) in workers.into_iter().enumerate() {
        let left = deadline.saturating_duration_since(Instant::now());
        let status = tokio::time::timeout(left, w.wait())
            .await
            .with_context(|| {
                format!("the workers did not finish within --limit {} s", args.limit)
            })??;
        if !status.success() {
            failed.push(i);
        }
    }
    let wall = started.elapsed().as_secs_f64();
    ensure!(
        failed.is_empty(),
        "{} worker(s) failed, the first w{}: see its log",
        failed.len(),
        failed[0]
    );

    let http = reqwest::Client::new();
    let get = |path: String| {
        let http = http.clone();
        let url = format!("{}{path}", server.base);
        async move {
            let r = http.get(&url).send().await?.error_for_status()?;
            anyhow::Ok(r.text().await?)
        }
    };
    let trials: Value =
        serde_json::from_str(&get(format!("/studies/{STUDY}/trials?limit=10000")).await?)?;
    let observations: Value =
        serde_json::from_str(&get(format!("/studies/{STUDY}/observations")).await?)?;
    let metrics = get("/metrics".to_string()).await?;
    let trials = trials["trials"].as_array().context("no trials")?;
    let observations = observations["observations"]
        .as_array()
        .context("no observations")?;
    let want = args.workers * args.trials;
    ensure!(trials.len() == want, "{} trials, not {want}", trials.len());
    let incomplete = trials.iter().filter(|t| t["state"] != "complete").count();
    ensure!(incomplete == 0, "{incomplete} trial(s) are not complete");
    let mut seen = std::collections::HashMap::new();
    for t in trials {
        seen.insert(t["trial"].as_i64(), (t["theta"][0].as_f64(), 0usize));
    }
    for o in observations {
        let entry = seen
            .get_mut(&o["trial"].as_i64())
            .with_context(|| format!("an observation of no trial: {o}"))?;
        ensure!(
            o["y"].as_f64() == entry.0,
            "observation {} has y {} but its trial's x is {:?}",
            o["id"],
            o["y"],
            entry.0
        );
        entry.1 += 1;
    }
    let wrong = seen.values().filter(|(_, n)| *n != 1).count();
    ensure!(
        wrong == 0,
        "{wrong} trial(s) do not have exactly one observation"
    );
    let errors = server_errors(&metrics);

    let (mut suggests, retries) = worker_logs(scratch, args.workers)?;
    ensure!(
        suggests.len() == want,
        "the workers logged {} trials, not {want}",
        suggests.len()
    );
    suggests.sort_by(f64::total_cmp);
    let q = |p: f64| suggests[((p * want as f64).ceil() as usize).clamp(1, want) - 1];
    println!("| exec workers | trials | wall s | trials per second | suggest p50 ms | p99 ms | max ms | 5xx | retries | lost or duplicated |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    println!(
        "| {} | {want} | {wall:.1} | {:.0} | {:.1} | {:.1} | {:.1} | {errors} | {retries} | 0 |",
        args.workers,
        want as f64 / wall,
        q(0.5),
        q(0.99),
        q(1.0),
    );
    ensure!(
        errors == 0,
        "the server answered {errors} request(s) with 5xx"
    );
    server.stop()
}

/// Requests the server answered with a 5xx status, from its Prometheus counters.
fn server_errors(metrics: &str) -> u64 {
    metrics
        .lines()
        .filter(|l| l.starts_with("besd_http_requests_total{") && l.contains("status=\"5"))
        .filter_map(|l| l.rsplit(' ').next()?.parse::<u64>().ok())
        .sum()
}

/// The suggest latencies the workers logged with each trial, and how many requests they
/// had to retry.
fn worker_logs(scratch: &Path, workers: usize) -> anyhow::Result<(Vec<f64>, usize)> {
    let mut suggests = Vec::new();
    let mut retries = 0;
    for i in 0..workers {
        let log = std::fs::read_to_string(scratch.join(format!("w{i}.log")))?;
        for line in log.lines() {
            if line.contains(" retrying") {
                retries += 1;
            }
            if let Some(ms) = line
                .split_once(" suggest_ms=")
                .and_then(|(_, rest)| rest.split(' ').next()?.parse::<f64>().ok())
            {
                suggests.push(ms);
            }
        }
    }
    Ok((suggests, retries))
}
