//! Studies: create (identical repeat 200, conflicting 409), list, show, delete.

use std::sync::Arc;

use axum::extract::State;
use axum::http::{HeaderMap, StatusCode};
use axum::response::Response;
use axum::routing::{get, post};
use axum::{Extension, Json, Router};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::domain::{parse_lease, rfc3339, StudyName};
use super::error::{AppError, ErrorBody};
use super::extract::{JsonBody, Path};
use super::idempotency::{self, answer};
use super::tokens::Access;
use super::App;
use crate::gp::fidelity::FidelityKernel;
use crate::rl::Task;
use crate::service::{BudgetCost, ServiceError, Study, StudyConfig, StudySummary};
use crate::space::{Goal, InitialDesign, Param, RecommendFrom, Space, Strategy};
use crate::store::{StudyCreated, TrialStatus};

pub(crate) fn router() -> Router<App> {
    Router::new()
        .route("/studies", post(create).get(list))
        .route("/studies/{name}", get(show).delete(delete))
}

/// POST /studies.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct CreateStudy {
    /// `[A-Za-z0-9._-]{1,64}`, not `.` or `..`.
    #[schema(pattern = "^[A-Za-z0-9._-]{1,64}$")]
    pub(crate) name: String,
    /// 1 to 1000 parameters with distinct names: floats, ints (each optionally on a log
    /// scale) and categories.
    #[schema(min_items = 1, max_items = 1000)]
    pub(crate) space: Vec<Param>,
    /// 1 to 1000 strictly increasing positive integers τ₁ < … < τ_max.
    #[schema(min_items = 1, max_items = 1000)]
    pub(crate) budgets: Vec<u64>,
    /// One cost per budget, each between 1e-12 and 1e20; defaults to the budgets.
    pub(crate) costs: Option<Vec<f64>>,
    pub(crate) goal: Goal,
    pub(crate) strategy: Option<Strategy>,
    /// How the study starts: a number of Latin-hypercube points (1–10000), each run at every
    /// budget, or `cost_aware` (docs/acquisition.md). Left out, a new study is `cost_aware`
    /// and an existing one (the same create again) keeps its own.
    pub(crate) initial_design: Option<InitialDesign>,
    /// Default 0, so identical creates match.
    pub(crate) seed: Option<u64>,
    /// Default lease of a handed-out trial in seconds (default 3600; 1 s to a year).
    #[schema(minimum = 1, maximum = 31536000)]
    pub(crate) lease_seconds: Option<u64>,
    /// One run to τ_max reports every smaller budget it passes (default false).
    pub(crate) checkpoints: Option<bool>,
    pub(crate) task: Option<Task>,
    /// The model's budget feature: `linear` is the paper's kernel, `power` learns
    /// g(τ) = (τ/τ_max)^β, `quadratic` adds g², `shared` adds a learning curve every design
    /// shares, `auto` picks among them at every refit (docs/model.md). Left out, a new study
    /// gets `auto` and an existing one (the same create again) keeps its own.
    pub(crate) fidelity_kernel: Option<FidelityKernel>,
    /// Where a besd study's recommendation comes from: `space` (the paper's argmax of the
    /// posterior mean at τ_max over Θ) or `long_runs` (over the θs run to at least half of
    /// τ_max). Left out, a new checkpointed study gets `long_runs`, any other `space`, and an
    /// existing one keeps its own. Only besd has the choice.
    pub(crate) recommend_from: Option<RecommendFrom>,
}

impl CreateStudy {
    /// The configuration with every default filled in, checked as the engine will use it.
    fn parse(self) -> Result<StudyConfig, AppError> {
        StudyName::parse(&self.name)?;
        // Space::new fills in and checks the costs; keep its answer as the canonical one.
        let space = Space::new(self.space, self.budgets.clone(), self.costs)?;
        let checkpoints = self.checkpoints.unwrap_or(false);
        let config = StudyConfig {
            name: self.name,
            space: space.params().to_vec(),
            budgets: self.budgets,
            costs: space.costs().to_vec(),
            goal: self.goal,
            strategy: self.strategy.unwrap_or_default(),
            initial_design: self.initial_design.unwrap_or(InitialDesign::COST_AWARE),
            seed: self.seed.unwrap_or(0),
            lease_seconds: parse_lease(self.lease_seconds.unwrap_or(3600))? as u64,
            checkpoints,
            task: self.task,
            fidelity_kernel: self.fidelity_kernel.unwrap_or(FidelityKernel::Auto),
            // Only besd has the choice (`StudyConfig::spec` refuses it for the others).
            recommend_from: self.recommend_from.unwrap_or(
                if self.strategy.unwrap_or_default() == Strategy::Besd {
                    RecommendFrom::default_for(checkpoints)
                } else {
                    RecommendFrom::Space
                },
            ),
        };
        config.spec()?;
        Ok(config)
    }
}

/// Trials by state.
#[derive(Debug, Clone, Default, Serialize, ToSchema)]
pub(crate) struct TrialCounts {
    pub(crate) queued: i64,
    pub(crate) pending: i64,
    pub(crate) complete: i64,
    pub(crate) abandoned: i64,
    pub(crate) failed: i64,
    pub(crate) expired: i64,
}

/// A study: its specification, its trials by state and what it has cost.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub(crate) struct StudyView {
    #[serde(flatten)]
    pub(crate) config: StudyConfig,
    /// RFC 3339.
    pub(crate) created_at: String,
    pub(crate) n_observations: i64,
    pub(crate) trials: TrialCounts,
    /// Total cost over every budget.
    pub(crate) cumulative_cost: f64,
    pub(crate) cost_by_budget: Vec<BudgetCost>,
}

impl StudyView {
    pub(crate) fn new(summary: &StudySummary) -> Self {
        let mut trials = TrialCounts::default();
        for &(status, n) in &summary.stats.trials {
            let slot = match status {
                TrialStatus::Queued => &mut trials.queued,
                TrialStatus::Pending => &mut trials.pending,
                TrialStatus::Complete => &mut trials.complete,
                TrialStatus::Abandoned => &mut trials.abandoned,
                TrialStatus::Failed => &mut trials.failed,
                TrialStatus::Expired => &mut trials.expired,
            };
            *slot = n;
        }
        let study = &summary.study;
        StudyView {
            config: study.config.clone(),
            created_at: rfc3339(study.created_at),
            n_observations: summary.n_observations,
            trials,
            cumulative_cost: summary.ledger.total(),
            cost_by_budget: summary.ledger.by_budget().to_vec(),
        }
    }
}

#[derive(Debug, Serialize, ToSchema)]
pub(crate) struct StudyList {
    pub(crate) studies: Vec<StudyView>,
}

fn render_created(created: &StudyCreated) -> crate::store::Answer {
    let status = if created.created { 201 } else { 200 };
    match StudySummary::of_created(created) {
        Ok(summary) => answer(status, &StudyView::new(&summary)),
        Err(e) => answer(500, &AppError::from(e).body()),
    }
}

#[utoipa::path(post, operation_id = "create_study", path = "/studies", tag = "studies", request_body = CreateStudy,
    params(("Idempotency-Key" = Option<String>, Header, description = "retry-safe key: 1 to 255 visible ASCII characters", pattern = "^[!-~]{1,255}$")),
    responses(
        (status = 201, description = "created", body = StudyView),
        (status = 200, description = "an identical study exists", body = StudyView),
        (status = 400, description = "malformed JSON", body = ErrorBody),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
        (status = 409, description = "the name exists with another spec, or the Idempotency-Key is reused or in flight", body = ErrorBody),
        (status = 413, description = "body over 1 MiB", body = ErrorBody),
        (status = 415, description = "not JSON", body = ErrorBody),
        (status = 422, description = "invalid specification", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn create(
    State(app): State<App>,
    headers: HeaderMap,
    body: JsonBody<CreateStudy>,
) -> Result<Response, AppError> {
    let kernel_given = body.value.fidelity_kernel.is_some();
    let design_given = body.value.initial_design.is_some();
    let from_given = body.value.recommend_from.is_some();
    let mut config = body.value.parse()?;
    if !(kernel_given && design_given && from_given) {
        // Left out, a setting whose default changed means "as the study has it": a study
        // stored before the change is still found by the request that created it, not
        // refused as a conflict.
        match app.service.study(&config.name).await {
            Ok(existing) => {
                if !kernel_given {
                    config.fidelity_kernel = existing.config.fidelity_kernel;
                }
                if !design_given {
                    config.initial_design = existing.config.initial_design;
                }
                if !from_given {
                    config.recommend_from = existing.config.recommend_from;
                }
            }
            Err(ServiceError::StudyNotFound(_)) => {}
            Err(error) => return Err(error.into()),
        }
    }
    let begin =
        idempotency::begin(&app, "POST /studies", &headers, &body.raw, render_created).await?;
    if let idempotency::Begin::Replay(response) = begin {
        return Ok(response);
    }
    let written = app.service.create_study(&config, begin.key()).await?;
    Ok(idempotency::finish(written, render_created))
}

#[utoipa::path(get, operation_id = "list_studies", path = "/studies", tag = "studies",
    responses(
        (status = 200, description = "every study", body = StudyList),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn list(
    State(app): State<App>,
    Extension(caller): Extension<Access>,
) -> Result<Json<StudyList>, AppError> {
    let studies = app.service.studies().await?;
    Ok(Json(StudyList {
        studies: studies
            .iter()
            .filter(|s| caller.may_see(&s.study.name))
            .map(StudyView::new)
            .collect(),
    }))
}

#[utoipa::path(get, operation_id = "get_study", path = "/studies/{name}", tag = "studies",
    params(("name" = String, Path, description = "study name")),
    responses(
        (status = 200, description = "the study", body = StudyView),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
        (status = 404, description = "no such study", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn show(
    State(app): State<App>,
    Path(name): Path<String>,
) -> Result<Json<StudyView>, AppError> {
    let study = app.study_in_path(&name).await?;
    let summary = app.service.summary(&study).await?;
    Ok(Json(StudyView::new(&summary)))
}

#[utoipa::path(delete, operation_id = "delete_study", path = "/studies/{name}", tag = "studies",
    params(("name" = String, Path, description = "study name")),
    responses(
        (status = 204, description = "the study and its whole history are gone"),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
        (status = 404, description = "no such study", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub(crate) async fn delete(
    State(app): State<App>,
    Path(name): Path<String>,
) -> Result<StatusCode, AppError> {
    let study = app.study_in_path(&name).await?;
    if app.service.delete_study(&study).await? {
        Ok(StatusCode::NO_CONTENT)
    } else {
        Err(not_found(&name))
    }
}

pub(crate) fn not_found(name: &str) -> AppError {
    ServiceError::StudyNotFound(name.to_string()).into()
}

/// Names in bodies must be valid (422); then they must exist (404).
pub(crate) async fn study_in_body(app: &App, name: &str) -> Result<Arc<Study>, AppError> {
    let name = StudyName::parse(name)?;
    app.study(&name).await
}
