//! POST /suggest: a worker's live trials first, then the user's enqueued trials, then new
//! ones from the engine. One study's suggestions are serialised by its engine lock, so
//! concurrent callers get different trials.

use std::sync::Arc;

use crate::error_code::ErrorCode;
use axum::extract::State;
use axum::http::HeaderMap;
use axum::response::Response;
use axum::routing::post;
use axum::Router;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::domain::{parse_lease, parse_worker, rfc3339};
use super::error::{AppError, ErrorBody};
use super::extract::JsonBody;
use super::idempotency::{self, answer};
use super::studies::study_in_body;
use super::theta::ThetaView;
use super::App;
use crate::service::Study;
use crate::space::Space;
use crate::store::{Answer, TrialRow};
use crate::trial::TrialPhase;

pub(crate) fn router() -> Router<App> {
    Router::new().route("/suggest", post(suggest))
}

/// POST /suggest.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct SuggestRequest {
    #[schema(pattern = "^[A-Za-z0-9._-]{1,64}$")]
    pub(crate) study: String,
    /// Who runs the trials: a worker that holds live trials gets those back first.
    #[schema(min_length = 1, max_length = 200)]
    pub(crate) worker: Option<String>,
    /// How many trials (1–100, default 1).
    #[schema(minimum = 1, maximum = 100)]
    pub(crate) count: Option<u64>,
    /// This call's lease instead of the study's (1 s to a year).
    #[schema(minimum = 1, maximum = 31536000)]
    pub(crate) lease_seconds: Option<u64>,
}

/// A trial to run: θ for budget τ, until the lease expires (heartbeat to extend it).
#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct SuggestedTrial {
    pub(crate) trial: i64,
    #[serde(flatten)]
    pub(crate) theta: ThetaView,
    pub(crate) tau: u64,
    /// RFC 3339.
    pub(crate) lease_expires_at: String,
    pub(crate) phase: TrialPhase,
    /// The acquisition value of the trial (gain per cost for besd); absent when none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(crate) acquisition: Option<f64>,
}

#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct SuggestResponse {
    pub(crate) trials: Vec<SuggestedTrial>,
}

fn render(space: &Space, trials: &[TrialRow]) -> Answer {
    let trials = trials
        .iter()
        .map(|t| SuggestedTrial {
            trial: t.id,
            theta: ThetaView::new(space, &t.theta),
            tau: t.tau,
            lease_expires_at: t.lease_expires_at.map(rfc3339).unwrap_or_default(),
            phase: t.phase,
            acquisition: t.acquisition,
        })
        .collect();
    answer(200, &SuggestResponse { trials })
}

/// The answer's renderer, which needs the study's space for θ's wire form.
// The store hands back a Vec; the signature must match it.
#[allow(clippy::ptr_arg)]
fn renderer(study: &Arc<Study>) -> impl Fn(&Vec<TrialRow>) -> Answer + Send + Sync + 'static {
    let study = Arc::clone(study);
    move |trials| render(&study.spec.space, trials)
}

#[utoipa::path(post, path = "/suggest", tag = "trials", request_body = SuggestRequest,
    params(("Idempotency-Key" = Option<String>, Header, description = "retry-safe key: 1 to 255 visible ASCII characters", pattern = "^[!-~]{1,255}$")),
    responses(
        (status = 200, description = "trials to run", body = SuggestResponse),
        (status = 400, description = "malformed JSON", body = ErrorBody),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
        (status = 404, description = "no such study", body = ErrorBody),
        (status = 409, description = "Idempotency-Key reused with another body or in flight", body = ErrorBody),
        (status = 413, description = "body over 1 MiB", body = ErrorBody),
        (status = 415, description = "not JSON", body = ErrorBody),
        (status = 422, description = "invalid request (count outside 1–100, bad name...)", body = ErrorBody),
        (status = 500, description = "the model computation failed", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn suggest(
    State(app): State<App>,
    headers: HeaderMap,
    body: JsonBody<SuggestRequest>,
) -> Result<Response, AppError> {
    let JsonBody { value: req, raw } = body;
    let study = study_in_body(&app, &req.study).await?;
    let count = req.count.unwrap_or(1);
    if !(1..=100).contains(&count) {
        return Err(AppError::invalid(
            ErrorCode::InvalidCount,
            format!("count = {count} must be between 1 and 100"),
        ));
    }
    let count = count as usize;
    let worker = parse_worker(req.worker)?;
    let lease = match req.lease_seconds {
        Some(seconds) => parse_lease(seconds)?,
        None => study.lease_seconds(),
    };
    let begin = idempotency::begin(&app, "POST /suggest", &headers, &raw, renderer(&study)).await?;
    if let idempotency::Begin::Replay(response) = begin {
        return Ok(response);
    }

    let suggested = app
        .service
        .suggest(&study, worker, count, lease, begin.key())
        .await?;
    if let Some(time) = suggested.model_time {
        app.metrics.record_suggest(time);
    }
    Ok(idempotency::finish(suggested.trials, renderer(&study)))
}
