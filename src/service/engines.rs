//! One engine per study, kept in memory and rebuilt from the database on first use after a
//! start: observations replayed in id order, then the persisted fits restored, so a restarted
//! server answers exactly as the old one would. Holding a study's lock serialises its model
//! work (so concurrent /suggest calls see each other's trials); observes never take it and
//! other studies have their own.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use tokio::sync::{Mutex as AsyncMutex, OwnedMutexGuard};

use super::{model_pool, ServiceError, ServiceResult, Study};
use crate::engine::{Engine, EngineError, Fit, Observation};
use crate::store::Store;

#[derive(Default)]
struct Slot {
    engine: Option<Engine>,
    /// The id of the last observation the engine has seen.
    seen: i64,
    /// The model size of the last recommendation recorded.
    recorded: usize,
}

#[derive(Default)]
pub(crate) struct Engines {
    slots: Mutex<HashMap<i64, Arc<AsyncMutex<Slot>>>>,
}

/// Exclusive use of one study's engine.
pub(crate) struct EngineGuard {
    slot: OwnedMutexGuard<Slot>,
    study: Arc<Study>,
    store: Store,
}

/// Observations are read from the store in pages of this many.
const PAGE: i64 = 10_000;

impl Engines {
    pub(crate) async fn lock(&self, study: &Arc<Study>, store: &Store) -> EngineGuard {
        let slot = {
            let mut slots = self.slots.lock().expect("engine map poisoned");
            slots.entry(study.id).or_default().clone()
        };
        EngineGuard {
            slot: slot.lock_owned().await,
            study: study.clone(),
            store: store.clone(),
        }
    }

    pub(crate) fn forget(&self, study_id: i64) {
        self.slots
            .lock()
            .expect("engine map poisoned")
            .remove(&study_id);
    }
}

impl EngineGuard {
    /// Brings the engine up to date with the database: built on first use, then fed the
    /// observations stored since.
    async fn sync(&mut self) -> ServiceResult<()> {
        let slot = &mut *self.slot;
        let fresh = slot.engine.is_none();
        if fresh {
            slot.engine = Some(Engine::new(self.study.spec.clone()));
            slot.seen = 0;
        }
        loop {
            let page = self
                .store
                .observations(self.study.id, Some(slot.seen), PAGE)
                .await?;
            let engine = slot.engine.as_mut().expect("engine was just built");
            for row in &page {
                let obs = Observation {
                    theta: row.theta.clone(),
                    tau: row.tau,
                    y: row.y,
                    y_var: row.y_var,
                    tag: row.tag.clone(),
                };
                if let Err(error) = engine.observe(obs) {
                    tracing::warn!(id = row.id, %error, "stored observation refused by the engine");
                }
                slot.seen = row.id;
            }
            if (page.len() as i64) < PAGE {
                break;
            }
        }
        if fresh {
            slot.recorded = self
                .store
                .last_recommendation(self.study.id)
                .await?
                .map_or(0, |r| r.n);
            let engine = slot.engine.as_mut().expect("engine was just built");
            for row in self.store.fits(self.study.id).await? {
                let fit = serde_json::from_str::<Fit>(&row.fit).map_err(|e| e.to_string());
                match fit.and_then(|f| f.check().map(|()| f)) {
                    Ok(fit) => engine.restore_fit(fit),
                    Err(error) => tracing::warn!(id = row.id, %error, "unreadable stored fit"),
                }
            }
        }
        Ok(())
    }

    /// Runs CPU work on the engine on the model pool, off the async runtime. It writes
    /// nothing: fits the work makes wait in the engine for the next `save_model`.
    pub(crate) async fn run<R, F>(&mut self, work: F) -> ServiceResult<R>
    where
        R: Send + 'static,
        F: FnOnce(&mut Engine) -> Result<R, EngineError> + Send + 'static,
    {
        self.sync().await?;
        let mut engine = self.slot.engine.take().expect("synced");
        let joined = model_pool::run(move || {
            let result = work(&mut engine);
            (engine, result)
        })
        .await;
        // A panic loses the engine; the next request rebuilds it from the database.
        let (engine, result) = joined.map_err(failed)?;
        self.slot.engine = Some(engine);
        Ok(result?)
    }

    /// The explicit save step: stores the fits the engine made since the last save and,
    /// when the model changed since the recommendation last recorded (new observations or a
    /// refit), what it recommends now. Fits are a pure function of the history (seeded
    /// from (seed, n)), so one that waits here until the next save is remade identically
    /// by a server restarted in between: saving them spares the refit, it is not what makes
    /// a restarted server answer the same.
    pub(crate) async fn save_model(&mut self) -> ServiceResult<()> {
        self.sync().await?;
        let mut engine = self.slot.engine.take().expect("synced");
        let recorded = self.slot.recorded;
        let joined = model_pool::run(move || {
            let mut fits = engine.take_new_fits();
            let changed = engine.n() != recorded || !fits.is_empty();
            let design = changed.then(|| engine.recommended_design().ok()).flatten();
            // The design may have needed a fit of its own: saved with it, not a step later.
            fits.extend(engine.take_new_fits());
            (engine, fits, design)
        })
        .await;
        let (engine, fits, design) = joined.map_err(failed)?;
        let n = engine.n();
        self.slot.engine = Some(engine);
        if !fits.is_empty() {
            let fits = fits
                .iter()
                .map(|f| serde_json::to_string(f).expect("fits serialise"))
                .collect();
            self.store.insert_fits(self.study.id, fits).await?;
        }
        if let Some(d) = design {
            self.store
                .insert_recommendation(self.study.id, n, d.theta, d.mean, d.std)
                .await?;
            self.slot.recorded = n;
        }
        Ok(())
    }
}

fn failed(panic: model_pool::Panicked) -> ServiceError {
    ServiceError::Internal(format!("the model computation failed: {panic}"))
}
