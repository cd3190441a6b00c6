//! The HTTP service: shared state, one router per resource, and the serve loop.

mod auth;
pub(crate) mod compute;
mod credentials;
mod dashboard;
mod domain;
mod engines;
mod error;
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
mod trials;

use std::collections::HashMap;
use std::future::Future;
use std::ops::Deref;
use std::sync::{Arc, RwLock};
use std::time::Duration;

use axum::response::IntoResponse;
use axum::Router;
use tokio::net::TcpListener;
use tower_http::catch_panic::CatchPanicLayer;

use error::AppError;

use domain::StudyName;
use engines::Engines;
use idempotency::InFlight;
use metrics::Metrics;
use studies::Study;

use crate::store::Store;

/// Shared state of every handler; cheap to clone.
#[derive(Clone)]
pub struct App(Arc<Inner>);

pub struct Inner {
    store: Store,
    /// Studies by name, loaded on first use.
    studies: RwLock<HashMap<String, Arc<Study>>>,
    engines: Engines,
    metrics: Metrics,
    inflight: InFlight,
    /// SHA-256 of the bearer token, when one is required.
    token: Option<[u8; 32]>,
}

impl Deref for App {
    type Target = Inner;
    fn deref(&self) -> &Inner {
        &self.0
    }
}

impl App {
    pub fn new(store: Store, token: Option<&str>) -> App {
        App(Arc::new(Inner {
            store,
            studies: RwLock::default(),
            engines: Engines::default(),
            metrics: Metrics::default(),
            inflight: InFlight::default(),
            token: token.map(credentials::digest),
        }))
    }

    pub fn store(&self) -> &Store {
        &self.store
    }

    /// The study, from memory or the database; 404 when there is none.
    async fn study(&self, name: &StudyName) -> Result<Arc<Study>, AppError> {
        if let Some(study) = self.studies.read().expect("poisoned").get(name.as_str()) {
            return Ok(study.clone());
        }
        let row = self
            .store
            .study(name.as_str())
            .await?
            .ok_or_else(|| studies::not_found(name.as_str()))?;
        let study = Arc::new(Study::from_row(&row)?);
        self.studies
            .write()
            .expect("poisoned")
            .insert(row.name.clone(), study.clone());
        Ok(study)
    }

    /// A name in a path: one that cannot be valid names no study (404).
    async fn study_in_path(&self, name: &str) -> Result<Arc<Study>, AppError> {
        let parsed = StudyName::parse(name).map_err(|_| studies::not_found(name))?;
        self.study(&parsed).await
    }

    fn forget_study(&self, study: &Study) {
        let mut studies = self.studies.write().expect("poisoned");
        if studies.get(&study.name).is_some_and(|s| s.id == study.id) {
            studies.remove(&study.name);
        }
        self.engines.forget(study.id);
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
    let store = app.store.clone();
    let purge = tokio::spawn(purge_idempotency(store.clone()));
    let result = serve::serve(listener, router(app), serve::HEADER_READ_TIMEOUT, shutdown).await;
    purge.abort();
    store.close().await;
    tracing::info!("stopped: every acknowledged write is on disk");
    result
}

/// Forgets Idempotency-Key answers after 24 h, checking every ten minutes.
async fn purge_idempotency(store: Store) {
    let mut tick = tokio::time::interval(Duration::from_secs(600));
    loop {
        tick.tick().await;
        if let Err(error) = store.purge_idempotency(24 * 3600 * 1000).await {
            tracing::warn!(%error, "could not purge old idempotency keys");
        }
    }
}
