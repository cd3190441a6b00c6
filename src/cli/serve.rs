//! `besd serve`: the optimisation service on SQLite.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use super::CliError;
use crate::server::{self, App};
use crate::store::Store;
use crate::telemetry::{self, LogFormat};

#[derive(Debug, Args)]
pub(crate) struct ServeArgs {
    /// Address to listen on.
    #[arg(long, env = "BESD_ADDR", default_value = "127.0.0.1:8080")]
    pub(crate) addr: String,
    /// SQLite database file (created if missing).
    #[arg(long, env = "BESD_DB", default_value = "besd.db")]
    pub(crate) db: PathBuf,
    /// Require `Authorization: Bearer <token>` on every route but /healthz.
    #[arg(long, env = "BESD_TOKEN", hide_env_values = true)]
    pub(crate) token: Option<String>,
    /// Request logs as human text or as JSON lines.
    #[arg(long, env = "BESD_LOG_FORMAT", value_enum, default_value = "text")]
    pub(crate) log_format: LogFormat,
    /// Threads for model work (fits, acquisition); 0 means one per core. They run at a lower
    /// priority than request handling, so using every core does not slow the HTTP side.
    #[arg(long, env = "BESD_ENGINE_THREADS", default_value_t = 0)]
    pub(crate) engine_threads: usize,
}

pub(crate) fn run(args: ServeArgs) -> Result<(), CliError> {
    if args.token.as_deref() == Some("") {
        return Err(CliError::usage("--token must not be empty"));
    }
    telemetry::init(args.log_format);
    crate::service::model_pool::configure(args.engine_threads);
    let runtime = tokio::runtime::Runtime::new().context("cannot start the async runtime")?;
    runtime.block_on(async {
        let store = Store::open(&args.db)
            .await
            .with_context(|| format!("cannot open the database {}", args.db.display()))?;
        let listener = tokio::net::TcpListener::bind(&args.addr)
            .await
            .with_context(|| format!("cannot listen on {}", args.addr))?;
        tracing::info!(
            addr = %listener.local_addr().context("no local address")?,
            db = %args.db.display(),
            auth = args.token.is_some(),
            "besd is serving"
        );
        let app = App::new(store, args.token.as_deref());
        server::run(listener, app, async {
            super::shutdown_signal().await;
            tracing::info!("shutting down: finishing requests and queued writes");
        })
        .await
        .context("the server stopped with an error")?;
        Ok::<(), CliError>(())
    })
}
