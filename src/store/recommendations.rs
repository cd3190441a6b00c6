//! The recommendation each time the model changed: the path θ* took, for the dashboard.

use rusqlite::params;
use sqlx::Row;

use super::rows::{theta_from, theta_json, RecommendationRow};
use super::{Store, StoreResult};

impl Store {
    /// Records what the model recommended with `n` observations.
    pub(crate) async fn insert_recommendation(
        &self,
        study_id: i64,
        n: usize,
        theta: Vec<f64>,
        mean: f64,
        std: Option<f64>,
    ) -> StoreResult<()> {
        let now = self.now();
        self.writer
            .run(move |c| {
                c.prepare_cached(
                    "INSERT INTO recommendations (study_id, n, theta, mean, std, created_at)
                     SELECT id, ?, ?, ?, ?, ? FROM studies WHERE id = ?",
                )?
                .execute(params![
                    n as i64,
                    theta_json(&theta),
                    mean,
                    std,
                    now,
                    study_id
                ])?;
                Ok(())
            })
            .await
    }

    /// The study's recommendations in the order they were made.
    pub async fn recommendations(&self, study_id: i64) -> StoreResult<Vec<RecommendationRow>> {
        self.recommendations_where(study_id, "ORDER BY id").await
    }

    async fn recommendations_where(
        &self,
        study_id: i64,
        order: &'static str,
    ) -> StoreResult<Vec<RecommendationRow>> {
        let sql = format!(
            "SELECT n, theta, mean, std, created_at FROM recommendations WHERE study_id = ? {order}"
        );
        let rows = sqlx::query(&sql)
            .bind(study_id)
            .fetch_all(&self.reads)
            .await?;
        rows.iter()
            .map(|row| {
                Ok(RecommendationRow {
                    n: row.try_get::<i64, _>("n")? as usize,
                    theta: theta_from(row.try_get("theta")?)?,
                    mean: row.try_get("mean")?,
                    std: row.try_get("std")?,
                    created_at: row.try_get("created_at")?,
                })
            })
            .collect()
    }

    /// The study's latest recommendation.
    pub(crate) async fn last_recommendation(
        &self,
        study_id: i64,
    ) -> StoreResult<Option<RecommendationRow>> {
        Ok(self
            .recommendations_where(study_id, "ORDER BY id DESC LIMIT 1")
            .await?
            .pop())
    }
}
