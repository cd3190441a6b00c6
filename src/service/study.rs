//! A study as the service holds it in memory: its stored configuration with every default
//! filled in, and the engine's specification built from it once, so it is valid by
//! construction.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use super::ServiceError;
use crate::gp::fidelity::FidelityKernel;
use crate::rl::Task;
use crate::space::{
    Goal, InitialDesign, Param, RecommendFrom, Space, SpecError, Strategy, StudySpec,
};
use crate::store::StudyRow;

/// A study's specification with every default filled in (what identical creates compare).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub(crate) struct StudyConfig {
    pub(crate) name: String,
    pub(crate) space: Vec<Param>,
    pub(crate) budgets: Vec<u64>,
    pub(crate) costs: Vec<f64>,
    pub(crate) goal: Goal,
    pub(crate) strategy: Strategy,
    pub(crate) initial_design: InitialDesign,
    pub(crate) seed: u64,
    pub(crate) lease_seconds: u64,
    pub(crate) checkpoints: bool,
    pub(crate) task: Option<Task>,
    /// The model's budget feature; absent means `linear` (studies stored before the field).
    // Not written when linear, so a linear study's stored spec is byte for byte what it was
    // before the field existed, and an identical create of such a study still matches it.
    #[serde(default, skip_serializing_if = "FidelityKernel::is_linear")]
    pub(crate) fidelity_kernel: FidelityKernel,
    /// Where besd's θ* comes from; absent means `space` (studies stored before the field),
    /// and not written then, for the same reason.
    #[serde(default, skip_serializing_if = "RecommendFrom::is_space")]
    pub(crate) recommend_from: RecommendFrom,
}

impl StudyConfig {
    pub(crate) fn spec(&self) -> Result<StudySpec, SpecError> {
        if self.strategy != Strategy::Besd && !self.recommend_from.is_space() {
            return Err(SpecError::RecommendFromNotBesd);
        }
        let space = Space::new(
            self.space.clone(),
            self.budgets.clone(),
            Some(self.costs.clone()),
        )?;
        StudySpec::new(
            space,
            self.goal,
            self.strategy,
            self.initial_design,
            self.seed,
            self.checkpoints,
        )
        .map(|s| {
            s.with_fidelity_kernel(self.fidelity_kernel)
                .with_recommend_from(self.recommend_from)
        })
    }
}

/// A study as the service holds it in memory: valid by construction.
#[derive(Debug)]
pub(crate) struct Study {
    pub(crate) id: i64,
    pub(crate) name: String,
    pub(crate) config: StudyConfig,
    pub(crate) spec: StudySpec,
    pub(crate) created_at: i64,
}

impl Study {
    pub(crate) fn from_row(row: &StudyRow) -> Result<Study, ServiceError> {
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

    pub(crate) fn lease_seconds(&self) -> i64 {
        self.config.lease_seconds as i64
    }
}
