//! `besd run`: serve a study by running a command for each trial (issue 15).
//!
//! A subcommand of its own rather than `besd worker --exec`: `worker` serves the paper's
//! simulated tasks and needs `--env` and `--seed`; this one needs a command, `--spec` and
//! `--timeout` instead, so one set of flags never depends on another.

use std::path::PathBuf;
use std::time::Duration;

use rand::Rng;

use super::CliError;
use crate::telemetry::{self, LogFormat};
use crate::worker::exec::{self, ExecConfig};
use crate::worker::{self, Client, RetryPolicy};

#[derive(Debug, clap::Args)]
#[command(
    after_help = "The command gets BESD_STUDY, BESD_TRIAL, BESD_TAU, BESD_PARAMS (a JSON object) \
and BESD_PARAM_<NAME> (the name upper-cased, other characters than A-Z, 0-9 and _ as _) in its \
environment, never BESD_TOKEN; {name}, {tau} and {trial} in its arguments are replaced. On \
stdout it prints a last line that is a number or {\"y\": .., \"y_var\": ..}, and may print \
{\"tau\": .., \"y\": ..} lines as it passes smaller budgets, each posted as it arrives."
)]
pub struct Args {
    /// The server's root URL, e.g. http://127.0.0.1:8080.
    #[arg(long, env = "BESD_SERVER")]
    server: String,
    /// The study to serve.
    #[arg(long)]
    study: String,
    /// A study specification (the JSON body of POST /studies): the study is created from it
    /// if it does not exist and must match it if it does. Its "name" may be left out.
    #[arg(long, value_name = "FILE")]
    spec: Option<PathBuf>,
    /// Seconds a trial may run; then the command's whole process group is killed and the
    /// trial fails.
    #[arg(long, value_name = "SECONDS")]
    timeout: Option<f64>,
    /// Stop after this many trials, completed or failed (default: run until Ctrl-C).
    #[arg(long)]
    max_trials: Option<usize>,
    /// Stop asking for trials once the study's cumulative cost reaches this.
    #[arg(long)]
    max_cost: Option<f64>,
    /// Stop with an error after this many failed trials in a row (0: never).
    #[arg(long, default_value_t = 5)]
    max_failures: usize,
    /// Bearer token, if the server requires one (prefer the environment: arguments are
    /// visible to every user of the machine).
    #[arg(long, env = "BESD_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// The worker's name (default: random); a restarted worker of the same name gets its
    /// live trials back first.
    #[arg(long)]
    worker: Option<String>,
    /// Log lines as human text or as JSON lines.
    #[arg(long, env = "BESD_LOG_FORMAT", value_enum, default_value = "text")]
    log_format: LogFormat,
    /// The command to run for each trial, with its arguments (put it after `--`).
    #[arg(
        required = true,
        trailing_var_arg = true,
        allow_hyphen_values = true,
        value_name = "COMMAND"
    )]
    command: Vec<String>,
}

pub(crate) fn run(args: Args) -> Result<(), CliError> {
    worker::check_study_name(&args.study).map_err(|e| CliError::usage(e.to_string()))?;
    let timeout = args
        .timeout
        .map(|s| {
            Duration::try_from_secs_f64(s)
                .ok()
                .filter(|d| !d.is_zero())
                .ok_or_else(|| {
                    CliError::usage(format!(
                        "--timeout must be a positive number of seconds, got {s}"
                    ))
                })
        })
        .transpose()?;
    if let Some(c) = args.max_cost {
        if !(c.is_finite() && c >= 0.0) {
            return Err(CliError::usage(format!(
                "--max-cost must be a non-negative number, got {c}"
            )));
        }
    }
    let spec = args.spec.as_deref().map(read_spec).transpose()?;
    let client = Client::new(&args.server, args.token, RetryPolicy::default())
        .map_err(|e| CliError::usage(e.to_string()))?;
    let config = ExecConfig {
        study: args.study,
        spec,
        command: args.command,
        worker: args.worker.unwrap_or_else(|| {
            format!(
                "run-{}-{:08x}",
                std::process::id(),
                rand::rng().random::<u32>()
            )
        }),
        timeout,
        max_trials: args.max_trials,
        max_cost: args.max_cost,
        max_failures: (args.max_failures > 0).then_some(args.max_failures),
    };
    telemetry::init(args.log_format);
    // One thread: the child's parent-death signal follows the thread that spawned it, and
    // the main thread lives as long as the worker.
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(anyhow::Error::from)?;
    let summary = runtime
        .block_on(exec::run(&client, &config, super::shutdown_signal()))
        .map_err(anyhow::Error::from)?;
    eprintln!(
        "worker {}: {} trial(s) completed, {} failed{}",
        config.worker,
        summary.completed,
        summary.failed,
        if summary.interrupted {
            ", interrupted"
        } else {
            ""
        }
    );
    Ok(())
}

/// The spec file's JSON, which must be an object.
fn read_spec(path: &std::path::Path) -> Result<serde_json::Value, CliError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::usage(format!("cannot read {}: {e}", path.display())))?;
    let value: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| CliError::usage(format!("{} is not JSON: {e}", path.display())))?;
    if !value.is_object() {
        return Err(CliError::usage(format!(
            "{} must hold a JSON object, the body of POST /studies",
            path.display()
        )));
    }
    Ok(value)
}
