//! Liveness and metrics.

use axum::routing::get;
use axum::{Json, Router};
use serde::Serialize;
use utoipa::ToSchema;

use super::{metrics, App};

pub(crate) fn router() -> Router<App> {
    Router::new()
        .route("/healthz", get(healthz))
        .route("/metrics", get(metrics::metrics))
}

#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct Health {
    /// Always "ok" when the server answers.
    pub(crate) status: String,
}

#[utoipa::path(get, path = "/healthz", tag = "service",
    responses((status = 200, description = "the server is up (no token needed)", body = Health)))]
pub(crate) async fn healthz() -> Json<Health> {
    Json(Health {
        status: "ok".into(),
    })
}
