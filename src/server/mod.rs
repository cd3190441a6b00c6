//! The HTTP service: shared state, one router per resource, and the serve loop.

pub mod access;
mod admin;
mod auth;
mod credentials;
mod dashboard;
mod domain;
mod error;
mod export;
mod extract;
mod health;
mod idempotency;
mod metrics;
mod model;
mod observations;
mod observe;
pub(crate) mod openapi;
mod request_id;
mod serve;
mod studies;
mod suggest;
mod theta;
pub mod tokens;
mod trials;

use std::future::Future;
use std::ops::Deref;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use axum::response::IntoResponse;
use axum::Router;
use tokio::net::TcpListener;
use tower_http::catch_panic::CatchPanicLayer;

use error::AppError;

use domain::StudyName;
use idempotency::InFlight;
use metrics::Metrics;
use tokens::Tokens;

use crate::service::{Service, Study};
use crate::store::Store;

/// Shared state of every handler; cheap to clone.
#[derive(Clone)]
pub struct App(Arc<Inner>);

pub struct Inner {
    service: Arc<Service>,
    metrics: Metrics,
    inflight: InFlight,
    /// The accepted tokens (as digests), when a token is required.
    tokens: Option<Tokens>,
    backup_dir: Option<PathBuf>,
}

/// How a server is set up beyond its service.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// `None`: the server is open (no token needed).
    pub tokens: Option<Tokens>,
    /// Where `POST /admin/backup` writes; `None`: the database's directory.
    pub backup_dir: Option<PathBuf>,
}

impl Deref for App {
    type Target = Inner;
    fn deref(&self) -> &Inner {
        &self.0
    }
}

impl App {
    pub fn new(store: Store, token: Option<&str>) -> App {
        App::with_service(Arc::new(Service::new(store)), token)
    }

    /// `token`, if any, is one admin token (`--token`).
    pub fn with_service(service: Arc<Service>, token: Option<&str>) -> App {
        let options = Options {
            tokens: token.map(Tokens::single_admin),
            ..Options::default()
        };
        App::with_options(service, options)
    }

    pub fn with_options(service: Arc<Service>, options: Options) -> App {
        App(Arc::new(Inner {
            service,
            metrics: Metrics::default(),
            inflight: InFlight::default(),
            tokens: options.tokens,
            backup_dir: options.backup_dir,
        }))
    }

    pub fn service(&self) -> &Service {
        &self.service
    }

    /// The study named in a body: a name that cannot be valid is 422, a missing study 404.
    async fn study(&self, name: &StudyName) -> Result<Arc<Study>, AppError> {
        Ok(self.service.study(name.as_str()).await?)
    }

    /// A name in a path: one that cannot be valid names no study (404).
    async fn study_in_path(&self, name: &str) -> Result<Arc<Study>, AppError> {
        let parsed = StudyName::parse(name).map_err(|_| studies::not_found(name))?;
        self.study(&parsed).await
    }
}

/// Every route, with auth, metrics, request logs and JSON errors for unknown routes.
pub fn router(app: App) -> Router {
    Router::new()
        .merge(dashboard::router())
        .merge(studies::router())
        .merge(suggest::router())
        .merge(observe::router())
        .merge(trials::router())
        .merge(observations::router())
        .merge(model::router())
        .merge(health::router())
        .merge(openapi::router())
        .merge(admin::router())
        .merge(export::router())
        .fallback(error::no_route)
        .method_not_allowed_fallback(error::wrong_method)
        .layer(axum::middleware::from_fn_with_state(
            app.clone(),
            auth::require_token,
        ))
        // A bug in a handler answers 500 in JSON instead of dropping the connection.
        // The panic hook has already written where and why.
        .layer(CatchPanicLayer::custom(|_| {
            AppError::internal("a handler panicked").into_response()
        }))
        .layer(axum::middleware::from_fn_with_state(
            app.clone(),
            metrics::track,
        ))
        .layer(axum::middleware::from_fn(request_id::track))
        .with_state(app)
}

/// Serves until `shutdown` resolves, then lets running requests finish and flushes the
/// store's queued writes.
pub async fn run(
    listener: TcpListener,
    app: App,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let service = app.service.clone();
    let purge = tokio::spawn({
        let service = service.clone();
        // Checks every ten minutes for Idempotency-Key answers past their lifetime.
        async move {
            service
                .purge_idempotency_every(Duration::from_secs(600))
                .await
        }
    });
    let result = serve::serve(listener, router(app), serve::HEADER_READ_TIMEOUT, shutdown).await;
    purge.abort();
    service.close().await;
    tracing::info!("stopped: every acknowledged write is on disk");
    result
}
