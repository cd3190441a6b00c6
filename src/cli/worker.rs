//! `besd worker`: serve a study with simulated trials (docs/commands.md).

use rand::Rng;

use super::CliError;
use crate::rl::Task;
use crate::telemetry::{self, LogFormat};
use crate::worker::{self, Client, RetryPolicy, WorkerConfig};

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// The server's root URL, e.g. http://127.0.0.1:8080.
    #[arg(long, env = "BESD_SERVER")]
    server: String,
    /// The study to serve; created for the task (strategy besd) if it does not exist.
    #[arg(long)]
    study: String,
    /// Task family: gw10, gw20, key or mc.
    #[arg(long)]
    env: String,
    /// Stop after this many completed trials (default: run until Ctrl-C).
    #[arg(long)]
    max_trials: Option<usize>,
    /// Stop asking for trials once the study's cumulative cost reaches this.
    #[arg(long)]
    max_cost: Option<f64>,
    /// Bearer token, if the server requires one.
    #[arg(long, env = "BESD_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// The worker's name (default: random); a restarted worker of the same name gets its
    /// live trials back first.
    #[arg(long)]
    worker: Option<String>,
    /// Seed of the environments and agents (default: random); trial i uses (seed, i).
    #[arg(long)]
    seed: Option<u64>,
    /// Log lines as human text or as JSON lines.
    #[arg(long, env = "BESD_LOG_FORMAT", value_enum, default_value = "text")]
    log_format: LogFormat,
}

pub(crate) fn run(args: Args) -> Result<(), CliError> {
    let task: Task = args
        .env
        .parse()
        .map_err(|e: crate::rl::RlError| CliError::usage(e.to_string()))?;
    worker::check_study_name(&args.study).map_err(|e| CliError::usage(e.to_string()))?;
    if let Some(c) = args.max_cost {
        if !(c.is_finite() && c >= 0.0) {
            return Err(CliError::usage(format!(
                "--max-cost must be a non-negative number, got {c}"
            )));
        }
    }
    let client = Client::new(&args.server, args.token, RetryPolicy::default())
        .map_err(|e| CliError::usage(e.to_string()))?;
    let config = WorkerConfig {
        study: args.study,
        task,
        worker: args.worker.unwrap_or_else(|| {
            format!(
                "worker-{}-{:08x}",
                std::process::id(),
                rand::rng().random::<u32>()
            )
        }),
        max_trials: args.max_trials,
        max_cost: args.max_cost,
        seed: args.seed.unwrap_or_else(|| rand::rng().random()),
    };
    telemetry::init(args.log_format);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(anyhow::Error::from)?;
    let summary = runtime
        .block_on(worker::run(&client, &config, super::shutdown_signal()))
        .map_err(anyhow::Error::from)?;
    // A simulation left running after Ctrl-C must not hold the process open.
    runtime.shutdown_background();
    eprintln!(
        "worker {}: {} trial(s) completed{}",
        config.worker,
        summary.completed,
        if summary.interrupted {
            ", interrupted"
        } else {
            ""
        }
    );
    Ok(())
}
