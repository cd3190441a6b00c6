//! The model's answers: recommendation, posterior prediction, acquisition values and the
//! fitted hyperparameters. Each runs on the study's engine, off the async runtime.

use crate::error_code::ErrorCode;
use axum::extract::State;
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

use super::domain::{rfc3339, Point};
use super::error::{AppError, ErrorBody};
use super::extract::{JsonBody, Path, Query};
use super::studies::study_in_body;
use super::theta::{ThetaIn, ThetaView};
use super::App;
use crate::engine::{ModelSnapshot, RecommendationRule};
use crate::service::Study;
use crate::space::{ParamValue, Params};

pub(crate) fn router() -> Router<App> {
    Router::new()
        .route("/recommendation", get(recommendation))
        .route("/predict", post(predict))
        .route("/acquisition", post(acquisition))
        .route("/studies/{name}/model", get(model))
}

/// Points in one request at most: bounds the work a request can ask for.
const MAX_POINTS: usize = 10_000;

#[derive(Debug, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub(crate) struct RecommendationQuery {
    #[param(pattern = "^[A-Za-z0-9._-]{1,64}$")]
    pub(crate) study: String,
}

/// The best observation, at τ_max when there is one there.
#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct BestObservedView {
    #[serde(flatten)]
    pub(crate) theta: ThetaView,
    pub(crate) tau: u64,
    pub(crate) y: f64,
}

#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct RecommendationView {
    /// θ* = argmax (argmin when minimising) of the posterior mean at τ_max, always a valid
    /// value of every parameter.
    #[serde(flatten)]
    pub(crate) theta: ThetaView,
    /// The rule that chose θ*.
    pub(crate) rule: RecommendationRule,
    /// Posterior mean of f(θ*, τ_max) (the observed mean for hyperband and random).
    pub(crate) mean: f64,
    /// Posterior standard deviation there; null for hyperband and random.
    pub(crate) std: Option<f64>,
    /// τ_max.
    pub(crate) tau: u64,
    /// Observations in the model.
    pub(crate) n: usize,
    /// Total cost spent so far.
    pub(crate) cumulative_cost: f64,
    /// The largest gain in score per unit cost one more experiment can bring (besd): a
    /// stopping signal. Null for the other strategies.
    pub(crate) best_gain_per_cost: Option<f64>,
    pub(crate) best_observed: Option<BestObservedView>,
}

#[utoipa::path(get, operation_id = "get_recommendation", path = "/recommendation", tag = "model",
    params(RecommendationQuery),
    responses(
        (status = 200, description = "the design believed best at τ_max", body = RecommendationView),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
        (status = 404, description = "no such study", body = ErrorBody),
        (status = 409, description = "model_not_ready: no observation yet", body = ErrorBody),
        (status = 422, description = "invalid query", body = ErrorBody),
        (status = 500, description = "the model computation failed", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn recommendation(
    State(app): State<App>,
    Query(query): Query<RecommendationQuery>,
) -> Result<Json<RecommendationView>, AppError> {
    let study = study_in_body(&app, &query.study).await?;
    let report = app.service.recommend(&study).await?;
    let (rec, cumulative_cost) = (report.recommendation, report.cumulative_cost);
    let space = &study.spec.space;
    Ok(Json(RecommendationView {
        theta: ThetaView::new(space, &rec.theta),
        rule: rec.rule,
        mean: rec.mean,
        std: rec.std,
        tau: rec.tau,
        n: rec.n,
        cumulative_cost,
        best_gain_per_cost: rec.best_gain_per_cost,
        best_observed: rec.best_observed.map(|b| BestObservedView {
            theta: ThetaView::new(space, &b.theta),
            tau: b.tau,
            y: b.y,
        }),
    }))
}

/// A point (θ, τ) of the study, θ given as `theta` or as `params` (exactly one).
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct PointIn {
    /// In space order: numbers, integers for int parameters, strings for categories.
    pub(crate) theta: Option<Vec<ParamValue>>,
    /// θ keyed by parameter name.
    #[schema(value_type = Option<std::collections::BTreeMap<String, ParamValue>>)]
    pub(crate) params: Option<Params>,
    pub(crate) tau: u64,
}

#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct PredictRequest {
    #[schema(pattern = "^[A-Za-z0-9._-]{1,64}$")]
    pub(crate) study: String,
    /// 1 to 10000 points.
    #[schema(min_items = 1, max_items = 10000)]
    pub(crate) points: Vec<PointIn>,
}

#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct PredictResponse {
    /// Posterior mean of f at each point (no noise, no fantasies).
    pub(crate) mean: Vec<f64>,
    /// Posterior variance of f at each point.
    pub(crate) variance: Vec<f64>,
}

fn points(study: &Study, points: Vec<PointIn>) -> Result<Vec<(Vec<f64>, u64)>, AppError> {
    if points.is_empty() || points.len() > MAX_POINTS {
        return Err(AppError::invalid(
            ErrorCode::InvalidPoints,
            format!("give 1 to {MAX_POINTS} points, not {}", points.len()),
        ));
    }
    points
        .into_iter()
        .map(|p| {
            let p = Point::parse(&study.spec, p.theta, p.params, p.tau)?;
            Ok((p.theta, p.tau))
        })
        .collect()
}

#[utoipa::path(post, path = "/predict", tag = "model", request_body = PredictRequest,
    responses(
        (status = 200, description = "posterior of f", body = PredictResponse),
        (status = 400, description = "malformed JSON", body = ErrorBody),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
        (status = 404, description = "no such study", body = ErrorBody),
        (status = 409, description = "model_not_ready: no observation yet", body = ErrorBody),
        (status = 413, description = "body over 1 MiB", body = ErrorBody),
        (status = 415, description = "not JSON", body = ErrorBody),
        (status = 422, description = "θ outside the box, τ not a budget, too many points", body = ErrorBody),
        (status = 500, description = "the model computation failed", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn predict(
    State(app): State<App>,
    body: JsonBody<PredictRequest>,
) -> Result<Json<PredictResponse>, AppError> {
    let req = body.value;
    let study = study_in_body(&app, &req.study).await?;
    let points = points(&study, req.points)?;
    let (mean, variance) = app.service.predict(&study, points).await?;
    Ok(Json(PredictResponse { mean, variance }))
}

#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct AcquisitionRequest {
    #[schema(pattern = "^[A-Za-z0-9._-]{1,64}$")]
    pub(crate) study: String,
    /// Candidates z = (θ, τ), 1 to 10000.
    #[schema(min_items = 1, max_items = 10000)]
    pub(crate) points: Vec<PointIn>,
    /// Θ′ to use exactly (each θ′ valid for the space, as an array in space order or an
    /// object by name, evaluated at τ_max); default: the engine's own.
    #[schema(min_items = 1, max_items = 10000)]
    pub(crate) discretization: Option<Vec<ThetaIn>>,
}

#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct AcquisitionResponse {
    /// Gain in score GiS(z) of each candidate.
    pub(crate) gis: Vec<f64>,
    /// GiS(z) / cost(τ).
    pub(crate) gis_per_cost: Vec<f64>,
}

#[utoipa::path(post, path = "/acquisition", tag = "model", request_body = AcquisitionRequest,
    responses(
        (status = 200, description = "acquisition values", body = AcquisitionResponse),
        (status = 400, description = "malformed JSON", body = ErrorBody),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
        (status = 404, description = "no such study", body = ErrorBody),
        (status = 409, description = "model_not_ready: no observation yet", body = ErrorBody),
        (status = 413, description = "body over 1 MiB", body = ErrorBody),
        (status = 415, description = "not JSON", body = ErrorBody),
        (status = 422, description = "θ outside the box, τ not a budget, too many points", body = ErrorBody),
        (status = 500, description = "the model computation failed", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn acquisition(
    State(app): State<App>,
    body: JsonBody<AcquisitionRequest>,
) -> Result<Json<AcquisitionResponse>, AppError> {
    let req = body.value;
    let study = study_in_body(&app, &req.study).await?;
    let points = points(&study, req.points)?;
    let discretization = match req.discretization {
        None => None,
        Some(d) if d.is_empty() || d.len() > MAX_POINTS => {
            return Err(AppError::invalid(
                ErrorCode::InvalidDiscretization,
                format!("the discretization needs 1 to {MAX_POINTS} points"),
            ))
        }
        Some(d) => Some(
            d.into_iter()
                .map(|theta| theta.parse(&study.spec.space))
                .collect::<Result<Vec<_>, _>>()?,
        ),
    };
    let (gis, gis_per_cost) = app
        .service
        .acquisition(&study, points, discretization)
        .await?;
    Ok(Json(AcquisitionResponse { gis, gis_per_cost }))
}

/// The fitted model and when it was fitted.
#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct ModelView {
    #[serde(flatten)]
    pub(crate) model: ModelSnapshot,
    /// RFC 3339 time of the fit in use; null before the first fit is stored.
    pub(crate) fitted_at: Option<String>,
}

#[utoipa::path(get, operation_id = "get_model", path = "/studies/{name}/model", tag = "model",
    params(("name" = String, Path, description = "study name")),
    responses(
        (status = 200, description = "the fitted hyperparameters", body = ModelView),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
        (status = 404, description = "no such study", body = ErrorBody),
        (status = 409, description = "model_not_ready: no observation yet", body = ErrorBody),
        (status = 500, description = "the model computation failed", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn model(
    State(app): State<App>,
    Path(name): Path<String>,
) -> Result<Json<ModelView>, AppError> {
    let study = app.study_in_path(&name).await?;
    let (m, fitted_at) = app.service.model(&study).await?;
    let fitted_at = fitted_at.map(rfc3339);
    Ok(Json(ModelView {
        model: m,
        fitted_at,
    }))
}
