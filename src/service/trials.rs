//! Trials: a suggestion (the worker's live trials first, then the user's enqueued ones, then
//! new ones from the engine), the user's own trials, the lease's changes, and the listing.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

use super::{Service, ServiceResult, Study};
use crate::engine::Trial;
use crate::store::{
    Handout, IdemKey, LeaseChange, NewTrial, ObservationRow, TrialFilter, TrialRow, Written,
};

/// A suggestion's trials, and how long the engine took to choose the new ones.
#[derive(Debug)]
pub(crate) struct Suggested {
    pub(crate) trials: Written<Vec<TrialRow>>,
    /// `None` when no new trial was needed.
    pub(crate) model_time: Option<Duration>,
}

/// A trial with the results it reported, by budget.
#[derive(Debug, Clone)]
pub(crate) struct TrialWithResults {
    pub(crate) trial: TrialRow,
    pub(crate) results: Vec<ObservationRow>,
}

fn engine_trial(row: TrialRow) -> Trial {
    Trial {
        theta: row.theta,
        tau: row.tau,
        tag: row.tag,
        state: row.status,
    }
}

impl Service {
    /// `count` trials for `worker` under a lease of `lease_seconds`. One study's suggestions
    /// are serialised by its engine's lock, so concurrent callers get different trials.
    pub(crate) async fn suggest(
        &self,
        study: &Arc<Study>,
        worker: Option<String>,
        count: usize,
        lease_seconds: i64,
        idem: Option<IdemKey>,
    ) -> ServiceResult<Suggested> {
        let mut engine = self.engines.lock(study, &self.store).await;
        let mut items = Vec::with_capacity(count);
        if let Some(worker) = &worker {
            for t in self.store.held_trials(study.id, worker, count).await? {
                items.push(Handout::Held(t.id));
            }
        }
        if items.len() < count {
            for t in self
                .store
                .queued_trials(study.id, count - items.len())
                .await?
            {
                items.push(Handout::Queued(t.id));
            }
        }
        let need = count - items.len();
        let mut model_time = None;
        if need > 0 {
            let trials: Vec<Trial> = self
                .store
                .all_trials(study.id)
                .await?
                .into_iter()
                .map(engine_trial)
                .collect();
            let start = Instant::now();
            let suggestions = engine.run(move |e| e.suggest(need, &trials)).await?;
            engine.save_model().await?;
            model_time = Some(start.elapsed());
            items.extend(suggestions.into_iter().map(|s| {
                Handout::New(NewTrial {
                    theta: s.theta,
                    tau: s.tau,
                    phase: s.phase.into(),
                    acquisition: s.acquisition.filter(|a| a.is_finite()),
                    tag: s.tag,
                })
            }));
        }
        let trials = self
            .store
            .hand_out(study.id, worker, lease_seconds, items, idem)
            .await?;
        drop(engine);
        Ok(Suggested { trials, model_time })
    }

    /// Queues a trial the user chose (θ and τ checked by the caller); the next suggestion
    /// hands it out first.
    pub(crate) async fn enqueue(
        &self,
        study: &Study,
        theta: Vec<f64>,
        tau: u64,
        idem: Option<IdemKey>,
    ) -> ServiceResult<Written<TrialRow>> {
        Ok(self
            .store
            .enqueue_trial(study.id, theta, tau, study.lease_seconds(), idem)
            .await?)
    }

    /// Extends, abandons or fails a trial's lease; the trial as it is then.
    pub(crate) async fn change_lease(
        &self,
        trial: i64,
        change: LeaseChange,
    ) -> ServiceResult<TrialWithResults> {
        let trial = self.store.change_lease(trial, change).await?;
        let results = self.store.results_of(&[trial.id]).await?;
        Ok(TrialWithResults { trial, results })
    }

    /// The name of the study trial `id` belongs to (none when there is no such trial).
    pub(crate) async fn study_of_trial(&self, id: i64) -> ServiceResult<Option<String>> {
        Ok(self.store.study_of_trial(id).await?)
    }

    /// The study's trials that pass `filter`, in id order, each with its results.
    pub(crate) async fn trials(
        &self,
        study: &Study,
        filter: TrialFilter,
    ) -> ServiceResult<Vec<TrialWithResults>> {
        let rows = self.store.list_trials(study.id, filter).await?;
        let ids: Vec<i64> = rows.iter().map(|t| t.id).collect();
        let mut results: HashMap<i64, Vec<ObservationRow>> = HashMap::new();
        for o in self.store.results_of(&ids).await? {
            results
                .entry(o.trial_id.unwrap_or_default())
                .or_default()
                .push(o);
        }
        Ok(rows
            .into_iter()
            .map(|trial| TrialWithResults {
                results: results.remove(&trial.id).unwrap_or_default(),
                trial,
            })
            .collect())
    }
}
