//! The model's answers (recommendation, prediction, acquisition values, the fitted
//! hyperparameters) and the history the dashboard draws.

use std::collections::HashMap;
use std::sync::Arc;

use super::{CostLedger, Service, ServiceError, ServiceResult, Study, StudySummary};
use crate::engine::{Engine, EngineError, ModelSnapshot, Recommendation};
use crate::store::{ObservationRow, RecommendationRow};

/// Observations are read from the store in pages of this many.
const PAGE: i64 = 10_000;

/// The recommendation and what the study has spent to reach it.
#[derive(Debug, Clone)]
pub(crate) struct RecommendationReport {
    pub(crate) recommendation: Recommendation,
    pub(crate) cumulative_cost: f64,
}

/// Everything a study's pictures show, read once.
#[derive(Debug, Clone)]
pub(crate) struct StudyHistory {
    pub(crate) summary: StudySummary,
    pub(crate) observations: Vec<ObservationRow>,
    /// `cost_after[k]`: the cost spent by the first k observations.
    pub(crate) cost_after: Vec<f64>,
    pub(crate) recommendations: Vec<RecommendationRow>,
}

impl StudyHistory {
    /// The cost spent once the model held `n` observations.
    pub(crate) fn cost_at(&self, n: usize) -> f64 {
        self.cost_after[n.min(self.cost_after.len() - 1)]
    }
}

impl Service {
    /// Runs `work` on the study's engine, brought up to date, on the model pool. It saves
    /// nothing (see `EngineGuard::save_model`).
    pub(crate) async fn with_model<R, F>(&self, study: &Arc<Study>, work: F) -> ServiceResult<R>
    where
        R: Send + 'static,
        F: FnOnce(&mut Engine) -> Result<R, EngineError> + Send + 'static,
    {
        self.engines.lock(study, &self.store).await.run(work).await
    }

    /// The design believed best at τ_max, recorded in the study's path of recommendations
    /// when the model changed since the last one.
    pub(crate) async fn recommend(
        &self,
        study: &Arc<Study>,
    ) -> ServiceResult<RecommendationReport> {
        let recommendation = {
            let mut engine = self.engines.lock(study, &self.store).await;
            let recommendation = engine.run(|e| e.recommend()).await?;
            engine.save_model().await?;
            recommendation
        };
        let stats = self.store.study_stats(study.id).await?;
        Ok(RecommendationReport {
            recommendation,
            cumulative_cost: CostLedger::from_stats(study, &stats).total(),
        })
    }

    /// The recommendation as the model holds it now, recording nothing; `None` before the
    /// first observation.
    pub(crate) async fn current_recommendation(
        &self,
        study: &Arc<Study>,
    ) -> ServiceResult<Option<Recommendation>> {
        match self.with_model(study, |e| e.recommend()).await {
            Ok(rec) => Ok(Some(rec)),
            Err(ServiceError::Engine(EngineError::NotReady)) => Ok(None),
            Err(error) => Err(error),
        }
    }

    /// Posterior mean and variance of f at each point (checked by the caller).
    pub(crate) async fn predict(
        &self,
        study: &Arc<Study>,
        points: Vec<(Vec<f64>, u64)>,
    ) -> ServiceResult<(Vec<f64>, Vec<f64>)> {
        self.with_model(study, move |e| e.predict(&points)).await
    }

    /// GiS and GiS per cost of each candidate, over `discretization` or the engine's own.
    pub(crate) async fn acquisition(
        &self,
        study: &Arc<Study>,
        points: Vec<(Vec<f64>, u64)>,
        discretization: Option<Vec<Vec<f64>>>,
    ) -> ServiceResult<(Vec<f64>, Vec<f64>)> {
        self.with_model(study, move |e| {
            e.acquisition(&points, discretization.as_deref())
        })
        .await
    }

    /// The fitted hyperparameters, and when the latest stored fit was made.
    pub(crate) async fn model(
        &self,
        study: &Arc<Study>,
    ) -> ServiceResult<(ModelSnapshot, Option<i64>)> {
        let snapshot = self.with_model(study, |e| e.model()).await?;
        let fitted_at = self.store.latest_fit_at(study.id).await?;
        Ok((snapshot, fitted_at))
    }

    /// The whole history with the cost after each observation, and the recorded
    /// recommendations.
    pub(crate) async fn history(&self, study: &Arc<Study>) -> ServiceResult<StudyHistory> {
        let summary = self.summary(study).await?;
        let mut observations = Vec::new();
        loop {
            let after = observations.last().map(|o: &ObservationRow| o.id);
            let page = self.store.observations(study.id, after, PAGE).await?;
            let full = page.len() as i64 == PAGE;
            observations.extend(page);
            if !full {
                break;
            }
        }
        let trial_tau: HashMap<i64, u64> = self
            .store
            .all_trials(study.id)
            .await?
            .into_iter()
            .map(|t| (t.id, t.tau))
            .collect();
        let cost_after = CostLedger::after_each(study, &observations, &trial_tau);
        Ok(StudyHistory {
            summary,
            observations,
            cost_after,
            recommendations: self.store.recommendations(study.id).await?,
        })
    }

    /// The recommendation last recorded for the study.
    pub(crate) async fn last_recommendation(
        &self,
        study: &Study,
    ) -> ServiceResult<Option<RecommendationRow>> {
        Ok(self.store.last_recommendation(study.id).await?)
    }
}
