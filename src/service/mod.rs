//! The application layer between HTTP and the engine. A `Service` owns the store, the studies
//! and engines held in memory (refilled from the store on first use), the model pool, and the
//! cost ledger, and offers the operations of the API as plain async methods: the server parses
//! a request, calls one of them and renders its answer; the experiment runner and tests drive
//! one without HTTP.
//!
//! Saving the model is an explicit step (`EngineGuard::save_model`): it stores the fits the
//! engine made and, when the model changed, what it now recommends. The operations that hand
//! out or report the recommended design run it (`suggest`, `recommend`); the model's other
//! answers (`predict`, `acquisition`, `model`, the dashboard's pictures) only read, and a fit
//! they make waits in memory for the next save.

mod cost_ledger;
mod engines;
mod error;
mod export;
mod model;
pub(crate) mod model_pool;
mod observe;
mod studies;
mod study;
mod trials;

#[cfg(test)]
mod tests;

use std::collections::HashMap;
use std::sync::{Arc, RwLock};
use std::time::Duration;

pub(crate) use cost_ledger::{BudgetCost, CostLedger};
pub(crate) use error::{ServiceError, ServiceResult};
pub(crate) use export::read_export;
pub(crate) use model::StudyHistory;
pub(crate) use observe::Observe;
pub(crate) use studies::StudySummary;
pub(crate) use study::{Study, StudyConfig};
pub(crate) use trials::TrialWithResults;

use engines::Engines;

use crate::store::{Backup, IdemKey, Sizes, Store, Written};
use crate::trial::{Clock, SystemClock};

/// The application: cheap to share behind an `Arc`.
pub struct Service {
    store: Store,
    /// Studies by name, loaded on first use.
    studies: RwLock<HashMap<String, Arc<Study>>>,
    engines: Engines,
}

impl Service {
    pub fn new(store: Store) -> Service {
        Service::with_clock(store, Arc::new(SystemClock))
    }

    /// A service whose time (stored times, lease expiry) is `clock`'s; tests pass a
    /// `ManualClock` to move past a lease without waiting for it.
    pub fn with_clock(store: Store, clock: Arc<dyn Clock>) -> Service {
        Service {
            store: store.with_clock(clock),
            studies: RwLock::default(),
            engines: Engines::default(),
        }
    }

    pub fn store(&self) -> &Store {
        &self.store
    }

    /// Finishes the queued writes and closes the database.
    pub(crate) async fn close(&self) {
        self.store.close().await;
    }

    /// The study, from memory or the database.
    pub(crate) async fn study(&self, name: &str) -> ServiceResult<Arc<Study>> {
        if let Some(study) = self.studies.read().expect("poisoned").get(name) {
            return Ok(study.clone());
        }
        let row = self
            .store
            .study(name)
            .await?
            .ok_or_else(|| ServiceError::StudyNotFound(name.to_string()))?;
        let study = Arc::new(Study::from_row(&row)?);
        self.studies
            .write()
            .expect("poisoned")
            .insert(row.name.clone(), study.clone());
        Ok(study)
    }

    fn forget_study(&self, study: &Study) {
        let mut studies = self.studies.write().expect("poisoned");
        if studies.get(&study.name).is_some_and(|s| s.id == study.id) {
            studies.remove(&study.name);
        }
        self.engines.forget(study.id);
    }

    /// What already happened under an Idempotency-Key (refused when the body differs).
    pub(crate) async fn replay<T: serde::de::DeserializeOwned>(
        &self,
        key: &IdemKey,
    ) -> ServiceResult<Option<Written<T>>> {
        Ok(self.store.replay(key).await?)
    }

    /// A consistent copy of the database at `out` (which must not exist), taken while serving.
    pub(crate) async fn backup(&self, out: &std::path::Path) -> ServiceResult<Backup> {
        Ok(self.store.backup(out).await?)
    }

    /// Observations over every study.
    pub(crate) async fn sizes(&self) -> ServiceResult<Sizes> {
        Ok(self.store.sizes().await?)
    }

    /// Forgets expired Idempotency-Key answers every `period`, until dropped.
    pub(crate) async fn purge_idempotency_every(&self, period: Duration) {
        let mut tick = tokio::time::interval(period);
        loop {
            tick.tick().await;
            if let Err(error) = self.store.purge_idempotency().await {
                tracing::warn!(%error, "could not purge old idempotency keys");
            }
        }
    }
}
