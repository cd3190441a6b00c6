//! Every model fit the engine makes, so a restarted server restores them instead of refitting.

use rusqlite::params;
use sqlx::Row;

use super::rows::FitRow;
use super::{Store, StoreResult};

impl Store {
    /// Stores the fits (the engine's JSON) with the current time as their `fitted_at`.
    pub(crate) async fn insert_fits(&self, study_id: i64, fits: Vec<String>) -> StoreResult<()> {
        let at = self.now();
        self.writer
            .run(move |c| {
                let mut insert = c.prepare_cached(
                    "INSERT INTO fits (study_id, fit, fitted_at)
                     SELECT id, ?, ? FROM studies WHERE id = ?",
                )?;
                for fit in fits {
                    insert.execute(params![fit, at, study_id])?;
                }
                Ok(())
            })
            .await
    }

    /// The study's fits in the order they were made.
    pub(crate) async fn fits(&self, study_id: i64) -> StoreResult<Vec<FitRow>> {
        let rows = sqlx::query("SELECT id, fit FROM fits WHERE study_id = ? ORDER BY id")
            .bind(study_id)
            .fetch_all(&self.reads)
            .await?;
        rows.iter()
            .map(|row| {
                Ok(FitRow {
                    id: row.try_get("id")?,
                    fit: row.try_get("fit")?,
                })
            })
            .collect()
    }
}

impl Store {
    /// When the study's latest fit was made.
    pub(crate) async fn latest_fit_at(&self, study_id: i64) -> StoreResult<Option<i64>> {
        Ok(
            sqlx::query_scalar("SELECT MAX(fitted_at) FROM fits WHERE study_id = ?")
                .bind(study_id)
                .fetch_one(&self.reads)
                .await?,
        )
    }
}
