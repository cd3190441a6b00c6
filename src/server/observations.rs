//! GET /studies/{name}/observations: the history Hⁿ in order, as JSON or CSV.

use crate::error_code::ErrorCode;
use std::fmt::Write;

use axum::extract::State;
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

use super::domain::rfc3339;
use super::error::{AppError, ErrorBody};
use super::extract::{Path, Query};
use super::theta::ThetaView;
use super::App;
use crate::space::Space;
use crate::store::ObservationRow;

pub(crate) fn router() -> Router<App> {
    Router::new().route("/studies/{name}/observations", get(list))
}

#[derive(Debug, Clone, Copy, Default, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub(crate) enum Format {
    #[default]
    Json,
    Csv,
}

#[derive(Debug, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub(crate) struct ObservationsQuery {
    /// `json` (default) or `csv`.
    #[param(inline)]
    pub(crate) format: Option<Format>,
    /// Only observations with a larger id (pagination).
    pub(crate) after: Option<i64>,
    /// At most this many (default: all).
    #[param(minimum = 1)]
    pub(crate) limit: Option<i64>,
}

#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct ObservationView {
    pub(crate) id: i64,
    /// The trial it answers; null for an import.
    pub(crate) trial: Option<i64>,
    #[serde(flatten)]
    pub(crate) theta: ThetaView,
    pub(crate) tau: u64,
    pub(crate) y: f64,
    pub(crate) y_var: Option<f64>,
    /// RFC 3339.
    pub(crate) created_at: String,
}

#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct ObservationList {
    pub(crate) observations: Vec<ObservationView>,
}

/// A CSV field, quoted when it must be (RFC 4180).
fn field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// One column per parameter, holding the user's values (a category by its name).
fn csv(space: &Space, rows: &[ObservationRow]) -> String {
    let mut out = String::from("id,trial");
    for p in space.params() {
        out.push(',');
        out.push_str(&field(&p.name));
    }
    out.push_str(",tau,y,y_var,created_at\n");
    for o in rows {
        let _ = write!(out, "{},", o.id);
        if let Some(t) = o.trial_id {
            let _ = write!(out, "{t}");
        }
        for (j, &x) in o.theta.iter().enumerate() {
            let _ = write!(out, ",{}", field(&space.value_text(j, x)));
        }
        let _ = write!(out, ",{},{},", o.tau, o.y);
        if let Some(v) = o.y_var {
            let _ = write!(out, "{v}");
        }
        let _ = writeln!(out, ",{}", rfc3339(o.created_at));
    }
    out
}

#[utoipa::path(get, operation_id = "list_observations", path = "/studies/{name}/observations", tag = "observations",
    params(("name" = String, Path, description = "study name"), ObservationsQuery),
    responses(
        (status = 200, description = "the history in id order; with format=csv one row per observation and one column per parameter",
            content((ObservationList = "application/json"), (String = "text/csv"))),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
        (status = 404, description = "no such study", body = ErrorBody),
        (status = 422, description = "invalid query", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn list(
    State(app): State<App>,
    Path(name): Path<String>,
    Query(query): Query<ObservationsQuery>,
) -> Result<Response, AppError> {
    let study = app.study_in_path(&name).await?;
    let limit = query.limit.unwrap_or(i64::MAX);
    if limit < 1 {
        return Err(AppError::invalid(
            ErrorCode::InvalidQuery,
            format!("limit = {limit} must be at least 1"),
        ));
    }
    let rows = app.service.observations(&study, query.after, limit).await?;
    Ok(match query.format.unwrap_or_default() {
        Format::Csv => (
            [(header::CONTENT_TYPE, "text/csv; charset=utf-8")],
            csv(&study.spec.space, &rows),
        )
            .into_response(),
        Format::Json => Json(ObservationList {
            observations: rows
                .into_iter()
                .map(|o| ObservationView {
                    id: o.id,
                    trial: o.trial_id,
                    created_at: rfc3339(o.created_at),
                    theta: ThetaView::new(&study.spec.space, &o.theta),
                    tau: o.tau,
                    y: o.y,
                    y_var: o.y_var,
                })
                .collect(),
        })
        .into_response(),
    })
}

#[cfg(test)]
mod tests {
    use super::field;

    #[test]
    fn csv_fields_are_quoted_when_needed() {
        assert_eq!(field("x1"), "x1");
        assert_eq!(field("a,b"), "\"a,b\"");
        assert_eq!(field("say \"hi\""), "\"say \"\"hi\"\"\"");
    }
}
