//! `GET /studies/{name}/export` and `POST /studies/import`: a study as one JSON document, and
//! that document recreated on this or another server, under its name or a new one.

use axum::extract::State;
use axum::http::StatusCode;
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::Deserialize;
use serde_json::Value;
use utoipa::IntoParams;

use super::domain::StudyName;
use super::error::{AppError, ErrorBody};
use super::extract::{JsonBody, Path, Query};
use super::studies::{not_found, StudyView};
use super::App;
use crate::service::read_export;
use crate::store::StudyExport;

pub(crate) fn router() -> Router<App> {
    Router::new()
        .route("/studies/{name}/export", get(export))
        .route("/studies/import", post(import))
}

#[utoipa::path(get, operation_id = "export_study", path = "/studies/{name}/export", tag = "studies",
    params(("name" = String, Path, description = "study name")),
    responses(
        (status = 200, description = "the study as one document (`format` \"besd-study\", `version` 1): \
            its stored spec, trials with states and leases, observations, fits and \
            recommendation history, each as stored", body = Object),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
        (status = 404, description = "no such study", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn export(
    State(app): State<App>,
    Path(name): Path<String>,
) -> Result<Json<StudyExport>, AppError> {
    StudyName::parse(&name).map_err(|_| not_found(&name))?;
    Ok(Json(app.service.export(&name).await?))
}

#[derive(Debug, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub(crate) struct ImportQuery {
    /// The name to import under (default: the document's `name`).
    name: Option<String>,
}

#[utoipa::path(post, operation_id = "import_study", path = "/studies/import", tag = "studies",
    params(ImportQuery),
    request_body(content = Object, description = "a document from GET /studies/{name}/export"),
    responses(
        (status = 201, description = "recreated: it answers as the exported study did", body = StudyView),
        (status = 400, description = "malformed JSON", body = ErrorBody),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
        (status = 409, description = "a study of that name exists: nothing was written", body = ErrorBody),
        (status = 422, description = "another format or version (`unsupported_export`), or a damaged \
            document (`invalid_export`), or an invalid name: nothing was written", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn import(
    State(app): State<App>,
    Query(query): Query<ImportQuery>,
    body: JsonBody<Value>,
) -> Result<(StatusCode, Json<StudyView>), AppError> {
    let doc = read_export(&body.value)?;
    let name = query.name.unwrap_or_else(|| doc.name.clone());
    StudyName::parse(&name)?;
    let name = app.service.import(doc, Some(name)).await?;
    let study = app.study_in_path(&name).await?;
    let summary = app.service.summary(&study).await?;
    Ok((StatusCode::CREATED, Json(StudyView::new(&summary))))
}
