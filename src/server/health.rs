//! Liveness, metrics and the OpenAPI document.

use axum::http::header;
use axum::response::IntoResponse;
use axum::routing::get;
use axum::{Json, Router};
use serde::Serialize;
use utoipa::ToSchema;

use super::error::ErrorBody;
use super::{metrics, openapi, App};

pub fn router() -> Router<App> {
    Router::new()
        .route("/healthz", get(healthz))
        .route("/metrics", get(metrics::metrics))
        .route("/openapi.yaml", get(spec))
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Health {
    /// Always "ok" when the server answers.
    pub status: String,
}

#[utoipa::path(get, path = "/healthz", tag = "service",
    responses((status = 200, description = "the server is up (no token needed)", body = Health)))]
pub async fn healthz() -> Json<Health> {
    Json(Health {
        status: "ok".into(),
    })
}

#[utoipa::path(get, operation_id = "get_openapi", path = "/openapi.yaml", tag = "service",
    responses(
        (status = 200, description = "this document", content_type = "application/yaml", body = Object),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub async fn spec() -> impl IntoResponse {
    (
        [(header::CONTENT_TYPE, "application/yaml")],
        openapi::yaml(),
    )
}
