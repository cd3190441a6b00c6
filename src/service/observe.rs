//! Observations: a trial's results, or an import without a trial. An observe only persists;
//! the engine learns it on the next operation that needs the model.

use super::{Service, ServiceResult, Study};
use crate::store::{IdemKey, Import, ObservationRow, ObserveResult, ResultIn, Written};

/// What an observe post means, once checked against the study.
#[derive(Debug, Clone)]
pub(crate) enum Observe {
    Trial { trial: i64, results: Vec<ResultIn> },
    Import(Import),
}

impl Service {
    pub(crate) async fn observe(
        &self,
        study: &Study,
        observe: Observe,
        idem: Option<IdemKey>,
    ) -> ServiceResult<Written<ObserveResult>> {
        Ok(match observe {
            Observe::Trial { trial, results } => {
                self.store
                    .observe_trial(study.id, trial, results, idem)
                    .await?
            }
            Observe::Import(import) => self.store.import(study.id, import, idem).await?,
        })
    }

    /// The history in id order, after `after`, at most `limit`.
    pub(crate) async fn observations(
        &self,
        study: &Study,
        after: Option<i64>,
        limit: i64,
    ) -> ServiceResult<Vec<ObservationRow>> {
        Ok(self.store.observations(study.id, after, limit).await?)
    }
}
