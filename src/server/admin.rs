//! `POST /admin/backup`: `besd backup` run by the server on its own database, into its backup
//! directory, for an admin token. The copy is written under a plain file name so that a
//! request can never choose where on the machine it lands.

use axum::extract::State;
use axum::routing::post;
use axum::{Json, Router};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::error::{AppError, ErrorBody};
use super::extract::JsonBody;
use super::App;
use crate::error_code::ErrorCode;

pub(crate) fn router() -> Router<App> {
    Router::new().route("/admin/backup", post(backup))
}

#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct BackupRequest {
    /// The copy's file name in the backup directory: 1 to 128 of A-Z a-z 0-9 . _ -, not
    /// starting with a dot (default `besd-<UTC time>.db`).
    #[schema(pattern = "^[A-Za-z0-9_-][A-Za-z0-9._-]{0,127}$")]
    pub(crate) name: Option<String>,
}

/// What the backup wrote.
#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct BackupReport {
    /// Where the copy is, on the server's machine.
    pub(crate) path: String,
    pub(crate) bytes: u64,
    /// Always `ok`: a copy that fails `PRAGMA integrity_check` is an error instead.
    pub(crate) integrity: String,
    pub(crate) studies: i64,
    pub(crate) observations: i64,
}

fn file_name(name: Option<String>) -> Result<String, AppError> {
    let Some(name) = name else {
        let t = time::OffsetDateTime::now_utc();
        return Ok(format!(
            "besd-{:04}{:02}{:02}T{:02}{:02}{:02}.{:03}Z.db",
            t.year(),
            u8::from(t.month()),
            t.day(),
            t.hour(),
            t.minute(),
            t.second(),
            t.millisecond()
        ));
    };
    let allowed = |c: char| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-');
    if (1..=128).contains(&name.len()) && name.chars().all(allowed) && !name.starts_with('.') {
        Ok(name)
    } else {
        Err(AppError::invalid(
            ErrorCode::InvalidName,
            format!(
                "backup name {name:?} must be 1 to 128 of A-Z a-z 0-9 . _ - and not start with ."
            ),
        ))
    }
}

#[utoipa::path(post, operation_id = "backup", path = "/admin/backup", tag = "service",
    request_body = Option<BackupRequest>,
    responses(
        (status = 201, description = "the copy is written and passed its integrity check", body = BackupReport),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
        (status = 409, description = "a file of that name exists: a backup never overwrites", body = ErrorBody),
        (status = 422, description = "invalid name", body = ErrorBody),
        (status = 503, description = "storage unavailable: the copy could not be written or checked", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn backup(
    State(app): State<App>,
    body: Option<JsonBody<Option<BackupRequest>>>,
) -> Result<(axum::http::StatusCode, Json<BackupReport>), AppError> {
    let name = file_name(body.and_then(|b| b.value).and_then(|r| r.name))?;
    let dir = match &app.backup_dir {
        Some(dir) => dir.clone(),
        None => app
            .service
            .store()
            .path()
            .parent()
            .map(|p| p.to_path_buf())
            .unwrap_or_default(),
    };
    let out = dir.join(name);
    let written = app.service.backup(&out).await?;
    tracing::info!(path = %out.display(), bytes = written.bytes, "backup written");
    Ok((
        axum::http::StatusCode::CREATED,
        Json(BackupReport {
            path: out.display().to_string(),
            bytes: written.bytes,
            integrity: "ok".into(),
            studies: written.studies,
            observations: written.observations,
        }),
    ))
}
