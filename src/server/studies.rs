//! Studies: create (identical repeat 200, conflicting 409), list, show, delete.

use std::sync::Arc;

use axum::extract::State;
use axum::http::{HeaderMap, StatusCode};
use axum::response::Response;
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::domain::{parse_lease, rfc3339, StudyName};
use super::error::{AppError, ErrorBody};
use super::extract::{JsonBody, Path};
use super::idempotency::{self, answer};
use super::App;
use crate::rl::Task;
use crate::space::{Goal, Param, Space, Strategy, StudySpec};
use crate::store::{StudyCreated, StudyRow, StudyStats, TrialStatus};

pub fn router() -> Router<App> {
    Router::new()
        .route("/studies", post(create).get(list))
        .route("/studies/{name}", get(show).delete(delete))
}

/// POST /studies.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateStudy {
    /// `[A-Za-z0-9._-]{1,64}`, not `.` or `..`.
    #[schema(pattern = "^[A-Za-z0-9._-]{1,64}$")]
    pub name: String,
    /// 1 to 1000 parameters with distinct names.
    #[schema(min_items = 1, max_items = 1000)]
    pub space: Vec<Param>,
    /// 1 to 1000 strictly increasing positive integers τ₁ < … < τ_max.
    #[schema(min_items = 1, max_items = 1000)]
    pub budgets: Vec<u64>,
    /// One cost per budget, each between 1e-12 and 1e20; defaults to the budgets.
    pub costs: Option<Vec<f64>>,
    pub goal: Goal,
    pub strategy: Option<Strategy>,
    /// Points of the Latin-hypercube initial design (1–10000, default 10).
    #[schema(minimum = 1, maximum = 10000)]
    pub initial_design: Option<usize>,
    /// Default 0, so identical creates match.
    pub seed: Option<u64>,
    /// Default lease of a handed-out trial in seconds (default 3600; 1 s to a year).
    #[schema(minimum = 1, maximum = 31536000)]
    pub lease_seconds: Option<u64>,
    /// One run to τ_max reports every smaller budget it passes (default false).
    pub checkpoints: Option<bool>,
    pub task: Option<Task>,
}

/// A study's specification with every default filled in (what identical creates compare).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct StudyConfig {
    pub name: String,
    pub space: Vec<Param>,
    pub budgets: Vec<u64>,
    pub costs: Vec<f64>,
    pub goal: Goal,
    pub strategy: Strategy,
    pub initial_design: usize,
    pub seed: u64,
    pub lease_seconds: u64,
    pub checkpoints: bool,
    pub task: Option<Task>,
}

impl StudyConfig {
    fn spec(&self) -> Result<StudySpec, AppError> {
        let space = Space::new(
            self.space.clone(),
            self.budgets.clone(),
            Some(self.costs.clone()),
        )?;
        Ok(StudySpec::new(
            space,
            self.goal,
            self.strategy,
            self.initial_design,
            self.seed,
            self.checkpoints,
        )?)
    }
}

impl CreateStudy {
    fn parse(self) -> Result<(StudyName, StudyConfig, StudySpec), AppError> {
        let name = StudyName::parse(&self.name)?;
        // Space::new fills in and checks the costs; keep its answer as the canonical one.
        let space = Space::new(self.space.clone(), self.budgets.clone(), self.costs)?;
        let config = StudyConfig {
            name: self.name,
            space: self.space,
            budgets: self.budgets,
            costs: space.costs().to_vec(),
            goal: self.goal,
            strategy: self.strategy.unwrap_or_default(),
            initial_design: self
                .initial_design
                .unwrap_or(StudySpec::DEFAULT_INITIAL_DESIGN),
            seed: self.seed.unwrap_or(0),
            lease_seconds: parse_lease(self.lease_seconds.unwrap_or(3600))? as u64,
            checkpoints: self.checkpoints.unwrap_or(false),
            task: self.task,
        };
        let spec = config.spec()?;
        Ok((name, config, spec))
    }
}

/// A study as the server holds it in memory: valid by construction.
#[derive(Debug)]
pub struct Study {
    pub id: i64,
    pub name: String,
    pub config: StudyConfig,
    pub spec: StudySpec,
    pub created_at: i64,
}

impl Study {
    pub fn from_row(row: &StudyRow) -> Result<Study, AppError> {
        let config: StudyConfig = serde_json::from_str(&row.spec)
            .map_err(|e| AppError::internal(format!("stored study spec is unreadable: {e}")))?;
        let spec = config.spec()?;
        Ok(Study {
            id: row.id,
            name: row.name.clone(),
            config,
            spec,
            created_at: row.created_at,
        })
    }

    /// What one experiment at budget τ costs (0 for a τ that is not a budget).
    pub fn cost_of(&self, tau: u64) -> f64 {
        let c = &self.config;
        c.budgets
            .iter()
            .position(|&b| b == tau)
            .map_or(0.0, |i| c.costs[i])
    }

    pub fn lease_seconds(&self) -> i64 {
        self.config.lease_seconds as i64
    }

    /// Cost spent: each completed trial once at its budget's cost, each import at its own.
    pub fn costs(&self, stats: &StudyStats) -> (f64, Vec<BudgetCost>) {
        let budgets = &self.config.budgets;
        let mut by_budget: Vec<BudgetCost> = budgets
            .iter()
            .zip(&self.config.costs)
            .map(|(&tau, &unit)| BudgetCost {
                tau,
                unit_cost: unit,
                completed_trials: 0,
                imports: 0,
                cost: 0.0,
            })
            .collect();
        for &(tau, n) in &stats.completed_by_tau {
            if let Some(b) = by_budget.iter_mut().find(|b| b.tau == tau) {
                b.completed_trials = n;
            }
        }
        for &(tau, n) in &stats.imports_by_tau {
            if let Some(b) = by_budget.iter_mut().find(|b| b.tau == tau) {
                b.imports = n;
            }
        }
        for b in &mut by_budget {
            b.cost = b.unit_cost * (b.completed_trials + b.imports) as f64;
        }
        (by_budget.iter().map(|b| b.cost).sum(), by_budget)
    }
}

/// What one budget has cost so far.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct BudgetCost {
    pub tau: u64,
    pub unit_cost: f64,
    pub completed_trials: i64,
    pub imports: i64,
    pub cost: f64,
}

/// Trials by state.
#[derive(Debug, Clone, Default, Serialize, ToSchema)]
pub struct TrialCounts {
    pub queued: i64,
    pub pending: i64,
    pub complete: i64,
    pub abandoned: i64,
    pub failed: i64,
    pub expired: i64,
}

/// A study: its specification, its trials by state and what it has cost.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct StudyView {
    #[serde(flatten)]
    pub config: StudyConfig,
    /// RFC 3339.
    pub created_at: String,
    pub n_observations: i64,
    pub trials: TrialCounts,
    /// Total cost over every budget.
    pub cumulative_cost: f64,
    pub cost_by_budget: Vec<BudgetCost>,
}

impl StudyView {
    pub fn new(study: &Study, n_observations: i64, stats: &StudyStats) -> Self {
        let mut trials = TrialCounts::default();
        for &(status, n) in &stats.trials {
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
        let (cumulative_cost, cost_by_budget) = study.costs(stats);
        StudyView {
            config: study.config.clone(),
            created_at: rfc3339(study.created_at),
            n_observations,
            trials,
            cumulative_cost,
            cost_by_budget,
        }
    }
}

#[derive(Debug, Serialize, ToSchema)]
pub struct StudyList {
    pub studies: Vec<StudyView>,
}

fn render_created(created: &StudyCreated) -> crate::store::Answer {
    let status = if created.created { 201 } else { 200 };
    match Study::from_row(&created.study) {
        Ok(study) => answer(
            status,
            &StudyView::new(&study, created.study.n_observations, &created.stats),
        ),
        Err(e) => answer(500, &e.body()),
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
pub async fn create(
    State(app): State<App>,
    headers: HeaderMap,
    body: JsonBody<CreateStudy>,
) -> Result<Response, AppError> {
    let (name, config, _spec) = body.value.parse()?;
    let begin = idempotency::begin(&app, "POST /studies", &headers, &body.raw).await?;
    if let idempotency::Begin::Replay(response) = begin {
        return Ok(response);
    }
    let spec = serde_json::to_string(&config).expect("configs serialise");
    let written = app
        .store
        .create_study(name.as_str().to_string(), spec, begin.idem(render_created))
        .await?;
    Ok(idempotency::finish(written, render_created))
}

#[utoipa::path(get, operation_id = "list_studies", path = "/studies", tag = "studies",
    responses(
        (status = 200, description = "every study", body = StudyList),
        (status = 401, description = "missing or wrong bearer token", body = ErrorBody),
        (status = 503, description = "storage unavailable", body = ErrorBody),
    ),
    security((), ("bearer" = [])))]
pub async fn list(State(app): State<App>) -> Result<Json<StudyList>, AppError> {
    let mut studies = Vec::new();
    for row in app.store.studies().await? {
        let study = Study::from_row(&row)?;
        let stats = app.store.study_stats(row.id).await?;
        studies.push(StudyView::new(&study, row.n_observations, &stats));
    }
    Ok(Json(StudyList { studies }))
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
pub async fn show(
    State(app): State<App>,
    Path(name): Path<String>,
) -> Result<Json<StudyView>, AppError> {
    let study = app.study_in_path(&name).await?;
    let row = app
        .store
        .study(&study.name)
        .await?
        .ok_or_else(|| not_found(&name))?;
    let stats = app.store.study_stats(study.id).await?;
    Ok(Json(StudyView::new(&study, row.n_observations, &stats)))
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
pub async fn delete(
    State(app): State<App>,
    Path(name): Path<String>,
) -> Result<StatusCode, AppError> {
    let study = app.study_in_path(&name).await?;
    app.forget_study(&study);
    if app.store.delete_study(study.name.clone()).await? {
        app.forget_study(&study);
        Ok(StatusCode::NO_CONTENT)
    } else {
        Err(not_found(&name))
    }
}

pub fn not_found(name: &str) -> AppError {
    AppError::not_found("study_not_found", format!("no study named {name:?}"))
}

/// Names in bodies must be valid (422); then they must exist (404).
pub async fn study_in_body(app: &App, name: &str) -> Result<Arc<Study>, AppError> {
    let name = StudyName::parse(name)?;
    app.study(&name).await
}
