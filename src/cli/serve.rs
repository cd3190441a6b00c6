//! `besd serve`: the optimisation service on SQLite.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use super::CliError;
use std::sync::Arc;

use crate::server::tokens::Tokens;
use crate::server::{self, App, Options};
use crate::service::Service;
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
    /// Require `Authorization: Bearer <token>` on every route but /healthz: one admin token.
    #[arg(long, env = "BESD_TOKEN", hide_env_values = true)]
    pub(crate) token: Option<String>,
    /// A TOML file of tokens, each a SHA-256 hash (`besd token hash`) with a role (read,
    /// write, admin) and optionally a study-name prefix; may go with --token.
    #[arg(long, env = "BESD_TOKENS")]
    pub(crate) tokens: Option<PathBuf>,
    /// Where `POST /admin/backup` writes its copies (default: the database's directory).
    #[arg(long, env = "BESD_BACKUP_DIR")]
    pub(crate) backup_dir: Option<PathBuf>,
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
    let from_file = match &args.tokens {
        Some(path) => Some(Tokens::load(path).map_err(CliError::usage)?),
        None => None,
    };
    let tokens = match (args.token.as_deref().map(Tokens::single_admin), from_file) {
        (Some(admin), Some(file)) => Some(admin.and(file)),
        (admin, file) => admin.or(file),
    };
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
        let addr = listener.local_addr().context("no local address")?;
        if tokens.is_none() && !addr.ip().is_loopback() {
            tracing::warn!(
                addr = %addr,
                "listening beyond this machine without a token: anyone who can reach it may \
                 change or delete every study (set --token or --tokens)"
            );
        }
        tracing::info!(
            addr = %addr,
            db = %args.db.display(),
            auth = tokens.is_some(),
            "besd is serving"
        );
        let options = Options {
            tokens,
            backup_dir: args.backup_dir.clone(),
        };
        let app = App::with_options(Arc::new(Service::new(store)), options);
        server::run(listener, app, async {
            super::shutdown_signal().await;
            tracing::info!("shutting down: finishing requests and queued writes");
        })
        .await
        .context("the server stopped with an error")?;
        Ok::<(), CliError>(())
    })
}
