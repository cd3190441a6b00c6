//! Studies: creation, the one listing of them with their counts, and deletion.

use std::sync::Arc;

use super::{CostLedger, Service, ServiceResult, Study, StudyConfig};
use crate::store::{IdemKey, StudyCreated, StudyStats, Written};

/// A study with what its summary is made of: counts by trial state, and what it has cost.
#[derive(Debug, Clone)]
pub(crate) struct StudySummary {
    pub(crate) study: Arc<Study>,
    pub(crate) n_observations: i64,
    pub(crate) stats: StudyStats,
    pub(crate) ledger: CostLedger,
}

impl StudySummary {
    fn new(study: Arc<Study>, n_observations: i64, stats: StudyStats) -> StudySummary {
        let ledger = CostLedger::from_stats(&study, &stats);
        StudySummary {
            study,
            n_observations,
            stats,
            ledger,
        }
    }

    /// The summary of a create's answer (the study as stored, new or found identical).
    pub(crate) fn of_created(created: &StudyCreated) -> ServiceResult<StudySummary> {
        let study = Arc::new(Study::from_row(&created.study)?);
        Ok(StudySummary::new(
            study,
            created.study.n_observations,
            created.stats.clone(),
        ))
    }
}

impl Service {
    /// Creates the study, or finds the identical one (a conflicting one is refused).
    pub(crate) async fn create_study(
        &self,
        config: &StudyConfig,
        idem: Option<IdemKey>,
    ) -> ServiceResult<Written<StudyCreated>> {
        let spec = serde_json::to_string(config).expect("configs serialise");
        Ok(self
            .store
            .create_study(config.name.clone(), spec, idem)
            .await?)
    }

    /// Every study in name order, with its summary.
    pub(crate) async fn studies(&self) -> ServiceResult<Vec<StudySummary>> {
        let mut out = Vec::new();
        for row in self.store.studies().await? {
            let study = Arc::new(Study::from_row(&row)?);
            let stats = self.store.study_stats(row.id).await?;
            out.push(StudySummary::new(study, row.n_observations, stats));
        }
        Ok(out)
    }

    /// The study's summary as it is now.
    pub(crate) async fn summary(&self, study: &Arc<Study>) -> ServiceResult<StudySummary> {
        let n_observations = self
            .store
            .study(&study.name)
            .await?
            .ok_or_else(|| super::ServiceError::StudyNotFound(study.name.clone()))?
            .n_observations;
        let stats = self.store.study_stats(study.id).await?;
        Ok(StudySummary::new(study.clone(), n_observations, stats))
    }

    /// Removes the study with its whole history; false when it was already gone.
    pub(crate) async fn delete_study(&self, study: &Study) -> ServiceResult<bool> {
        self.forget_study(study);
        let deleted = self.store.delete_study(study.name.clone()).await?;
        // A request that loaded the study meanwhile must not keep the deleted one.
        self.forget_study(study);
        Ok(deleted)
    }
}
