//! A study as the service holds it in memory: its stored configuration with every default
//! filled in, and the engine's specification built from it once, so it is valid by
//! construction.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::ServiceError;
use crate::rl::Task;
use crate::space::{Goal, Param, Space, SpecError, Strategy, StudySpec};
use crate::store::StudyRow;

/// One coordinate of the box Θ.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ParamSpec {
    #[schema(min_length = 1)]
    pub name: String,
    /// Bounds lie within ±1e100 and high − low ≥ 1e-100.
    #[schema(minimum = -1e100, maximum = 1e100)]
    pub low: f64,
    #[schema(minimum = -1e100, maximum = 1e100)]
    pub high: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum GoalName {
    Minimize,
    Maximize,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema, Default)]
#[serde(rename_all = "lowercase")]
pub enum StrategyName {
    #[default]
    Besd,
    Ei,
    Lcb,
    Hyperband,
    Random,
}

/// A simulated task the study optimises (DESIGN §5), for `besd worker` and pictures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum TaskName {
    Gw10,
    Gw20,
    Key,
    Mc,
}

impl TaskName {
    pub fn task(self) -> Task {
        match self {
            TaskName::Gw10 => Task::Gw10,
            TaskName::Gw20 => Task::Gw20,
            TaskName::Key => Task::Key,
            TaskName::Mc => Task::Mc,
        }
    }
}

/// A study's specification with every default filled in (what identical creates compare).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct StudyConfig {
    pub name: String,
    pub space: Vec<ParamSpec>,
    pub budgets: Vec<u64>,
    pub costs: Vec<f64>,
    pub goal: GoalName,
    pub strategy: StrategyName,
    pub initial_design: usize,
    pub seed: u64,
    pub lease_seconds: u64,
    pub checkpoints: bool,
    pub task: Option<TaskName>,
}

impl StudyConfig {
    pub fn spec(&self) -> Result<StudySpec, SpecError> {
        let params = self
            .space
            .iter()
            .map(|p| Param {
                name: p.name.clone(),
                low: p.low,
                high: p.high,
            })
            .collect();
        let space = Space::new(params, self.budgets.clone(), Some(self.costs.clone()))?;
        let goal = match self.goal {
            GoalName::Minimize => Goal::Minimize,
            GoalName::Maximize => Goal::Maximize,
        };
        let strategy = match self.strategy {
            StrategyName::Besd => Strategy::Besd,
            StrategyName::Ei => Strategy::Ei,
            StrategyName::Lcb => Strategy::Lcb,
            StrategyName::Hyperband => Strategy::Hyperband,
            StrategyName::Random => Strategy::Random,
        };
        StudySpec::new(
            space,
            goal,
            strategy,
            self.initial_design,
            self.seed,
            self.checkpoints,
        )
    }
}

/// A study as the service holds it in memory: valid by construction.
#[derive(Debug)]
pub struct Study {
    pub id: i64,
    pub name: String,
    pub config: StudyConfig,
    pub spec: StudySpec,
    pub created_at: i64,
}

impl Study {
    pub fn from_row(row: &StudyRow) -> Result<Study, ServiceError> {
        let config: StudyConfig = serde_json::from_str(&row.spec)
            .map_err(|e| ServiceError::Internal(format!("stored study spec is unreadable: {e}")))?;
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
}
