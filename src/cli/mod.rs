//! The `besd` command line: one module per subcommand, each owning its arguments and `run`.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod backup;
mod bench_exec;
mod bench_load;
mod bench_optimizer;
mod experiment;
mod healthcheck;
mod openapi;
mod run;
mod serve;
mod simulate;
mod worker;

/// What a subcommand can fail with: a usage error (exit status 2) or anything else (1).
#[derive(Debug, thiserror::Error)]
pub(crate) enum CliError {
    #[error("{0}")]
    Usage(String),
    #[error(transparent)]
    Other(#[from] anyhow::Error),
}

impl CliError {
    pub(crate) fn usage(message: impl Into<String>) -> Self {
        CliError::Usage(message.into())
    }
}

/// The whole command line. Public so that tests can check that the command lines written in
/// deploy recipes parse, without running them.
#[derive(Debug, Parser)]
#[command(
    name = "besd",
    version,
    about = "Bayesian exploratory subgoal design: cost-aware multi-fidelity Bayesian optimisation"
)]
pub struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(Debug, Subcommand)]
pub(crate) enum Command {
    /// Run the optimisation service (HTTP + SQLite).
    Serve(serve::ServeArgs),
    /// Print the OpenAPI document the server serves.
    Openapi,
    /// Exit 0 when a server's /healthz answers (for container health checks).
    Healthcheck(healthcheck::HealthcheckArgs),
    /// A consistent copy of a database while its server keeps writing.
    Backup(backup::BackupArgs),
    /// Score one subgoal design on one environment of a simulated task.
    Simulate(simulate::Args),
    /// Serve a study with simulated trials: suggest, simulate, observe.
    Worker(worker::Args),
    /// Serve a study by running a command for each trial: suggest, run, observe.
    Run(run::Args),
    /// Reproduce the paper's Figure 2 and Table 1.
    Experiment(experiment::Args),
    /// Measure the service under load over loopback: observe throughput, latencies, baseline.
    BenchLoad(bench_load::BenchLoadArgs),
    /// Measure one server under many `besd run` workers over loopback: lost trials, p99.
    BenchExec(bench_exec::BenchExecArgs),
    /// The engine in process on multi-fidelity test problems: regret against cost, every strategy.
    BenchOptimizer(bench_optimizer::Args),
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result: Result<(), CliError> = match cli.command {
        Command::Serve(args) => serve::run(args),
        Command::Openapi => openapi::run(),
        Command::Healthcheck(args) => healthcheck::run(args),
        Command::Backup(args) => backup::run(args),
        Command::Simulate(args) => simulate::run(args),
        Command::Worker(args) => worker::run(args),
        Command::Run(args) => run::run(args),
        Command::Experiment(args) => experiment::run(args),
        Command::BenchLoad(args) => bench_load::run(args),
        Command::BenchExec(args) => bench_exec::run(args),
        Command::BenchOptimizer(args) => bench_optimizer::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(CliError::Usage(message)) => {
            eprintln!("error: {message}");
            ExitCode::from(2)
        }
        Err(CliError::Other(error)) => {
            eprintln!("error: {error:#}");
            ExitCode::FAILURE
        }
    }
}

/// Resolves on Ctrl-C (SIGINT) or SIGTERM; a signal that cannot be watched never fires.
pub(crate) async fn shutdown_signal() {
    let interrupt = async {
        if tokio::signal::ctrl_c().await.is_err() {
            std::future::pending::<()>().await;
        }
    };
    #[cfg(unix)]
    let terminate = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending().await,
        }
    };
    #[cfg(not(unix))]
    let terminate = std::future::pending::<()>();
    tokio::select! {
        () = interrupt => {},
        () = terminate => {},
    }
}
