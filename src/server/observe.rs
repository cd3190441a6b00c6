//! POST /observe: results of a trial (one budget at a time or all at once), or an import
//! of lab history without a trial. An observe only persists; the engine learns it on the
//! next request that needs the model.

use crate::error_code::ErrorCode;
use axum::extract::State;
use axum::http::HeaderMap;
use axum::response::Response;
use axum::routing::post;
use axum::Router;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::domain::{Point, Score};
use super::error::{AppError, ErrorBody};
use super::extract::JsonBody;
use super::idempotency::{self, answer};
use super::studies::study_in_body;
use super::App;
use crate::service::{Observe, Study};
use crate::space::{ParamValue, Params};
use crate::store::{Answer, Import, ObserveResult, ResultIn};

pub(crate) fn router() -> Router<App> {
    Router::new().route("/observe", post(observe))
}

/// POST /observe, in one of three forms: `{study, trial, y, y_var?}` (the trial's budget,
/// or `tau` for a smaller one it passed), `{study, trial, results: [{tau, y, y_var?}]}`, or
/// without a trial `{study, theta, tau, y, y_var?}` (an import: always a new replicate).
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct ObserveRequest {
    #[schema(pattern = "^[A-Za-z0-9._-]{1,64}$")]
    pub(crate) study: String,
    pub(crate) trial: Option<i64>,
    /// An import's θ in space order: numbers, integers for int parameters, strings for
    /// categories (or give `params`).
    pub(crate) theta: Option<Vec<ParamValue>>,
    /// An import's θ keyed by parameter name (or give `theta`).
    #[schema(value_type = Option<std::collections::BTreeMap<String, ParamValue>>)]
    pub(crate) params: Option<Params>,
    #[schema(minimum = 1)]
    pub(crate) tau: Option<u64>,
    #[schema(minimum = -1e12, maximum = 1e12)]
    pub(crate) y: Option<f64>,
    /// Within-environment variance of y (≥ 0).
    #[schema(minimum = 0)]
    pub(crate) y_var: Option<f64>,
    #[schema(min_items = 1)]
    pub(crate) results: Option<Vec<ResultItem>>,
}

/// The score reached at one budget.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct ResultItem {
    #[schema(minimum = 1)]
    pub(crate) tau: u64,
    #[schema(minimum = -1e12, maximum = 1e12)]
    pub(crate) y: f64,
    #[schema(minimum = 0)]
    pub(crate) y_var: Option<f64>,
}

#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct ObserveResponse {
    /// The ids of the observations this post stands for.
    pub(crate) observations: Vec<i64>,
    /// Observations of the study when they were stored.
    pub(crate) n: i64,
}

fn form_error(message: &str) -> AppError {
    AppError::invalid(ErrorCode::InvalidRequest, message)
}

fn parse(study: &Study, req: ObserveRequest) -> Result<Observe, AppError> {
    let budget = |tau: u64| -> Result<u64, AppError> {
        study.spec.space.budget_index(tau)?;
        Ok(tau)
    };
    match req.trial {
        Some(trial) => {
            if req.theta.is_some() || req.params.is_some() {
                return Err(form_error(
                    "with a trial, theta is the trial's: leave theta and params out",
                ));
            }
            let results = match (req.y, req.results) {
                (Some(y), None) => {
                    let score = Score::parse(y, req.y_var)?;
                    vec![ResultIn {
                        tau: req.tau.map(budget).transpose()?,
                        y: score.y,
                        y_var: score.y_var,
                    }]
                }
                (None, Some(results)) => {
                    if req.tau.is_some() || req.y_var.is_some() {
                        return Err(form_error("with results, give tau and y_var inside each"));
                    }
                    if results.is_empty() {
                        return Err(form_error("results must not be empty"));
                    }
                    results
                        .into_iter()
                        .map(|r| {
                            let score = Score::parse(r.y, r.y_var)?;
                            Ok(ResultIn {
                                tau: Some(budget(r.tau)?),
                                y: score.y,
                                y_var: score.y_var,
                            })
                        })
                        .collect::<Result<_, AppError>>()?
                }
                _ => return Err(form_error("with a trial, give either y or results")),
            };
            Ok(Observe::Trial { trial, results })
        }
        None => {
            if req.results.is_some() {
                return Err(form_error(
                    "results need a trial; import one observation at a time",
                ));
            }
            let (Some(tau), Some(y)) = (req.tau, req.y) else {
                return Err(form_error(
                    "give a trial, or theta (or params), tau and y to import an observation",
                ));
            };
            let point = Point::parse(&study.spec, req.theta, req.params, tau)?;
            let score = Score::parse(y, req.y_var)?;
            Ok(Observe::Import(Import {
                theta: point.theta,
                tau: point.tau,
                y: score.y,
                y_var: score.y_var,
            }))
        }
    }
}

fn render(result: &ObserveResult) -> Answer {
    answer(
        200,
        &ObserveResponse {
            observations: result.observations.clone(),
            n: result.n,
        },
    )
}

#[utoipa::path(post, path = "/observe", tag = "observations", request_body = ObserveRequest,
    params(("Idempotency-Key" = Option<String>, Header, description = "retry-safe key: 1 to 255 visible ASCII characters", pattern = "^[!-~]{1,255}$")),
    responses(
        (status = 200, description = "stored (or an identical repeat)", body = ObserveResponse),
        (status = 400, description = "malformed JSON", body = ErrorBody),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
        (status = 404, description = "no such study or trial", body = ErrorBody),
        (status = 409, description = "another result for that budget exists, or the Idempotency-Key is reused or in flight", body = ErrorBody),
        (status = 413, description = "body over 1 MiB", body = ErrorBody),
        (status = 415, description = "not JSON", body = ErrorBody),
        (status = 422, description = "invalid observation (θ outside the box, τ not a budget or above the trial's, |y| > 1e12, negative y_var...)", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn observe(
    State(app): State<App>,
    headers: HeaderMap,
    body: JsonBody<ObserveRequest>,
) -> Result<Response, AppError> {
    let JsonBody { value: req, raw } = body;
    let study = study_in_body(&app, &req.study).await?;
    let observe = parse(&study, req)?;
    let begin = idempotency::begin(&app, "POST /observe", &headers, &raw, render).await?;
    if let idempotency::Begin::Replay(response) = begin {
        return Ok(response);
    }
    let written = app.service.observe(&study, observe, begin.key()).await?;
    Ok(idempotency::finish(written, render))
}
