//! Trials: enqueue the user's own, list a study's, and the lease's heartbeat, abandon and
//! fail.

use std::sync::Arc;

use crate::error_code::ErrorCode;
use axum::extract::State;
use axum::http::HeaderMap;
use axum::response::Response;
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

use super::domain::{rfc3339, Point};
use super::error::{AppError, ErrorBody};
use super::extract::{JsonBody, Path, Query};
use super::idempotency::{self, answer};
use super::studies::study_in_body;
use super::theta::ThetaView;
use super::App;
use crate::service::{Study, TrialWithResults};
use crate::space::{ParamValue, Params, Space};
use crate::store::{Answer, LeaseChange, ObservationRow, TrialFilter, TrialRow, TrialStatus};
use crate::trial::TrialPhase;

pub(crate) fn router() -> Router<App> {
    Router::new()
        .route("/trials", post(enqueue))
        .route("/trials/{id}/heartbeat", post(heartbeat))
        .route("/trials/{id}/abandon", post(abandon))
        .route("/trials/{id}/fail", post(fail))
        .route("/studies/{name}/trials", get(list))
}

/// One result a trial reported.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub(crate) struct TrialResult {
    pub(crate) observation: i64,
    pub(crate) tau: u64,
    pub(crate) y: f64,
    pub(crate) y_var: Option<f64>,
}

#[derive(Debug, Clone, Serialize, ToSchema)]
pub(crate) struct TrialView {
    pub(crate) trial: i64,
    pub(crate) study: String,
    #[serde(flatten)]
    pub(crate) theta: ThetaView,
    pub(crate) tau: u64,
    pub(crate) state: TrialStatus,
    pub(crate) phase: TrialPhase,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) acquisition: Option<f64>,
    pub(crate) worker: Option<String>,
    /// RFC 3339; null unless handed out and not finished.
    pub(crate) lease_expires_at: Option<String>,
    pub(crate) reason: Option<String>,
    pub(crate) created_at: String,
    pub(crate) updated_at: String,
    pub(crate) results: Vec<TrialResult>,
}

impl TrialView {
    /// `results` are the trial's own; `space` is its study's.
    fn new(space: &Space, t: &TrialRow, results: &[ObservationRow]) -> Self {
        let live = matches!(t.status, TrialStatus::Pending | TrialStatus::Expired);
        TrialView {
            trial: t.id,
            study: t.study.clone(),
            theta: ThetaView::new(space, &t.theta),
            tau: t.tau,
            state: t.status,
            phase: t.phase,
            acquisition: t.acquisition,
            worker: t.worker.clone(),
            lease_expires_at: t.lease_expires_at.filter(|_| live).map(rfc3339),
            reason: t.reason.clone(),
            created_at: rfc3339(t.created_at),
            updated_at: rfc3339(t.updated_at),
            results: results
                .iter()
                .map(|o| TrialResult {
                    observation: o.id,
                    tau: o.tau,
                    y: o.y,
                    y_var: o.y_var,
                })
                .collect(),
        }
    }
}

impl TrialView {
    fn of(space: &Space, t: &TrialWithResults) -> Self {
        TrialView::new(space, &t.trial, &t.results)
    }
}

/// POST /trials: a trial the user chose; the next /suggest hands it out first.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct EnqueueRequest {
    #[schema(pattern = "^[A-Za-z0-9._-]{1,64}$")]
    pub(crate) study: String,
    /// In space order: numbers, integers for int parameters, strings for categories (or give
    /// `params`).
    pub(crate) theta: Option<Vec<ParamValue>>,
    /// θ keyed by parameter name (or give `theta`).
    #[schema(value_type = Option<std::collections::BTreeMap<String, ParamValue>>)]
    pub(crate) params: Option<Params>,
    pub(crate) tau: u64,
}

/// The answer's renderer, which needs the study's space for θ's wire form.
fn render_enqueued(study: &Arc<Study>) -> impl Fn(&TrialRow) -> Answer + Send + Sync + 'static {
    let study = Arc::clone(study);
    move |trial| answer(201, &TrialView::new(&study.spec.space, trial, &[]))
}

#[utoipa::path(post, operation_id = "enqueue_trial", path = "/trials", tag = "trials", request_body = EnqueueRequest,
    params(("Idempotency-Key" = Option<String>, Header, description = "retry-safe key: 1 to 255 visible ASCII characters", pattern = "^[!-~]{1,255}$")),
    responses(
        (status = 201, description = "queued", body = TrialView),
        (status = 400, description = "malformed JSON", body = ErrorBody),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
        (status = 404, description = "no such study", body = ErrorBody),
        (status = 409, description = "Idempotency-Key reused with another body or in flight", body = ErrorBody),
        (status = 413, description = "body over 1 MiB", body = ErrorBody),
        (status = 415, description = "not JSON", body = ErrorBody),
        (status = 422, description = "θ outside the box or τ not a budget", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn enqueue(
    State(app): State<App>,
    headers: HeaderMap,
    body: JsonBody<EnqueueRequest>,
) -> Result<Response, AppError> {
    let JsonBody { value: req, raw } = body;
    let study = study_in_body(&app, &req.study).await?;
    let point = Point::parse(&study.spec, req.theta, req.params, req.tau)?;
    let begin = idempotency::begin(
        &app,
        "POST /trials",
        &headers,
        &raw,
        render_enqueued(&study),
    )
    .await?;
    if let idempotency::Begin::Replay(response) = begin {
        return Ok(response);
    }
    let written = app
        .service
        .enqueue(&study, point.theta, point.tau, begin.key())
        .await?;
    Ok(idempotency::finish(written, render_enqueued(&study)))
}

async fn change(app: &App, id: i64, change: LeaseChange) -> Result<Json<TrialView>, AppError> {
    let trial = app.service.change_lease(id, change).await?;
    let study = app.study_in_path(&trial.trial.study).await?;
    Ok(Json(TrialView::of(&study.spec.space, &trial)))
}

#[utoipa::path(post, operation_id = "heartbeat_trial", path = "/trials/{id}/heartbeat", tag = "trials",
    params(("id" = i64, Path, description = "trial id")),
    responses(
        (status = 200, description = "the lease is extended by its length", body = TrialView),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
        (status = 404, description = "no such trial", body = ErrorBody),
        (status = 409, description = "the trial has no live lease (finished, expired or queued)", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn heartbeat(
    State(app): State<App>,
    Path(id): Path<i64>,
) -> Result<Json<TrialView>, AppError> {
    change(&app, id, LeaseChange::Heartbeat).await
}

#[utoipa::path(post, operation_id = "abandon_trial", path = "/trials/{id}/abandon", tag = "trials",
    params(("id" = i64, Path, description = "trial id")),
    responses(
        (status = 200, description = "abandoned: no longer a fantasy; a late result is still accepted", body = TrialView),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
        (status = 404, description = "no such trial", body = ErrorBody),
        (status = 409, description = "the trial is already finished or expired", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn abandon(
    State(app): State<App>,
    Path(id): Path<i64>,
) -> Result<Json<TrialView>, AppError> {
    change(&app, id, LeaseChange::Abandon).await
}

/// The body is optional: a bare POST fails the trial without a reason.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct FailRequest {
    /// Why the run failed (at most 2000 characters).
    #[schema(max_length = 2000)]
    pub(crate) reason: Option<String>,
}

#[utoipa::path(post, operation_id = "fail_trial", path = "/trials/{id}/fail", tag = "trials", request_body = Option<FailRequest>,
    params(("id" = i64, Path, description = "trial id")),
    responses(
        (status = 200, description = "failed: no longer a fantasy", body = TrialView),
        (status = 400, description = "malformed JSON", body = ErrorBody),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
        (status = 404, description = "no such trial", body = ErrorBody),
        (status = 409, description = "the trial is already finished or expired", body = ErrorBody),
        (status = 413, description = "body over 1 MiB", body = ErrorBody),
        (status = 415, description = "not JSON", body = ErrorBody),
        (status = 422, description = "invalid reason", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn fail(
    State(app): State<App>,
    Path(id): Path<i64>,
    body: Option<JsonBody<Option<FailRequest>>>,
) -> Result<Json<TrialView>, AppError> {
    // No body, `null` and `{}` all mean "no reason", as the schema says.
    let reason = body.and_then(|b| b.value).and_then(|r| r.reason);
    if reason.as_ref().is_some_and(|r| r.chars().count() > 2000) {
        return Err(AppError::invalid(
            ErrorCode::InvalidReason,
            "reason must be at most 2000 characters",
        ));
    }
    change(&app, id, LeaseChange::Fail(reason)).await
}

#[derive(Debug, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub(crate) struct TrialsQuery {
    /// Only trials in this state.
    pub(crate) state: Option<TrialStatus>,
    /// Only trials with a larger id (pagination).
    pub(crate) after: Option<i64>,
    /// At most this many (1–10000, default 1000).
    #[param(minimum = 1, maximum = 10000)]
    pub(crate) limit: Option<i64>,
}

#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct TrialList {
    pub(crate) trials: Vec<TrialView>,
}

#[utoipa::path(get, operation_id = "list_trials", path = "/studies/{name}/trials", tag = "trials",
    params(("name" = String, Path, description = "study name"), TrialsQuery),
    responses(
        (status = 200, description = "trials in id order", body = TrialList),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
        (status = 404, description = "no such study", body = ErrorBody),
        (status = 422, description = "invalid query", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn list(
    State(app): State<App>,
    Path(name): Path<String>,
    Query(query): Query<TrialsQuery>,
) -> Result<Json<TrialList>, AppError> {
    let study = app.study_in_path(&name).await?;
    let limit = query.limit.unwrap_or(1000);
    if !(1..=10_000).contains(&limit) {
        return Err(AppError::invalid(
            ErrorCode::InvalidQuery,
            format!("limit = {limit} must be between 1 and 10000"),
        ));
    }
    let filter = TrialFilter {
        status: query.state,
        after: query.after,
        limit,
    };
    let trials = app.service.trials(&study, filter).await?;
    Ok(Json(TrialList {
        trials: trials
            .iter()
            .map(|t| TrialView::of(&study.spec.space, t))
            .collect(),
    }))
}
