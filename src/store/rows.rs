//! What the store hands back: plain rows, decoded from their columns.

use serde::{Deserialize, Serialize};
use sqlx::sqlite::{Sqlite, SqliteRow};

use super::{StoreError, StoreResult};
use crate::trial::{TrialPhase, TrialStatus};

/// A value both drivers can read out of a column.
pub(super) trait Column:
    rusqlite::types::FromSql + sqlx::Type<Sqlite> + for<'r> sqlx::Decode<'r, Sqlite>
{
}

impl<T> Column for T where
    T: rusqlite::types::FromSql + sqlx::Type<Sqlite> + for<'r> sqlx::Decode<'r, Sqlite>
{
}

/// A result row read by column name: the read pool's (sqlx) and the writer's (rusqlite)
/// alike, so each row type has one decoder.
pub(super) trait Columns {
    fn get<T: Column>(&self, name: &str) -> StoreResult<T>;
}

impl Columns for SqliteRow {
    fn get<T: Column>(&self, name: &str) -> StoreResult<T> {
        Ok(sqlx::Row::try_get(self, name)?)
    }
}

impl Columns for rusqlite::Row<'_> {
    fn get<T: Column>(&self, name: &str) -> StoreResult<T> {
        Ok(rusqlite::Row::get(self, name)?)
    }
}

pub(super) fn theta_json(theta: &[f64]) -> String {
    serde_json::to_string(theta).expect("finite numbers serialise")
}

pub(super) fn theta_from(text: &str) -> StoreResult<Vec<f64>> {
    serde_json::from_str(text)
        .map_err(|e| StoreError::Unavailable(format!("corrupt theta column: {e}")))
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StudyRow {
    pub id: i64,
    pub(crate) name: String,
    /// The canonical JSON of the study's specification (the server owns its meaning).
    pub(crate) spec: String,
    pub(crate) n_observations: i64,
    pub(crate) created_at: i64,
}

impl StudyRow {
    pub(super) fn from_row(row: &impl Columns) -> StoreResult<Self> {
        Ok(StudyRow {
            id: row.get("id")?,
            name: row.get("name")?,
            spec: row.get("spec")?,
            n_observations: row.get("n_observations")?,
            created_at: row.get("created_at")?,
        })
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct TrialRow {
    pub(crate) id: i64,
    pub(crate) study_id: i64,
    /// The study's name.
    pub(crate) study: String,
    pub(crate) theta: Vec<f64>,
    pub(crate) tau: u64,
    pub(crate) status: TrialStatus,
    pub(crate) phase: TrialPhase,
    pub(crate) acquisition: Option<f64>,
    pub(crate) tag: Option<String>,
    pub(crate) worker: Option<String>,
    pub(crate) lease_seconds: i64,
    pub(crate) lease_expires_at: Option<i64>,
    pub(crate) reason: Option<String>,
    pub(crate) created_at: i64,
    pub(crate) updated_at: i64,
}

impl TrialRow {
    pub(super) fn from_row(row: &impl Columns, now: i64) -> StoreResult<Self> {
        let lease_expires_at: Option<i64> = row.get("lease_expires_at")?;
        let state: String = row.get("state")?;
        let phase: String = row.get("phase")?;
        let tau: i64 = row.get("tau")?;
        Ok(TrialRow {
            id: row.get("id")?,
            study_id: row.get("study_id")?,
            study: row.get::<Option<String>>("study")?.unwrap_or_default(),
            theta: theta_from(&row.get::<String>("theta")?)?,
            tau: tau as u64,
            status: TrialStatus::at(&state, lease_expires_at, now)
                .ok_or_else(|| StoreError::Unavailable(format!("corrupt state {state:?}")))?,
            phase: TrialPhase::parse(&phase)
                .ok_or_else(|| StoreError::Unavailable(format!("corrupt phase {phase:?}")))?,
            acquisition: row.get("acquisition")?,
            tag: row.get("tag")?,
            worker: row.get("worker")?,
            lease_seconds: row.get("lease_seconds")?,
            lease_expires_at,
            reason: row.get("reason")?,
            created_at: row.get("created_at")?,
            updated_at: row.get("updated_at")?,
        })
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ObservationRow {
    pub(crate) id: i64,
    pub(crate) trial_id: Option<i64>,
    /// The study's observation count right after this one was stored.
    pub(crate) seq: i64,
    pub(crate) theta: Vec<f64>,
    pub(crate) tau: u64,
    pub(crate) y: f64,
    pub(crate) y_var: Option<f64>,
    /// The tag of the trial it answers (for the engine), `None` for imports.
    pub(crate) tag: Option<String>,
    pub(crate) created_at: i64,
}

impl ObservationRow {
    /// Expects the observation's columns and a `tag` column (joined from its trial).
    pub(super) fn from_row(row: &impl Columns) -> StoreResult<Self> {
        let tau: i64 = row.get("tau")?;
        Ok(ObservationRow {
            id: row.get("id")?,
            trial_id: row.get("trial_id")?,
            seq: row.get("seq")?,
            theta: theta_from(&row.get::<String>("theta")?)?,
            tau: tau as u64,
            y: row.get("y")?,
            y_var: row.get("y_var")?,
            tag: row.get("tag")?,
            created_at: row.get("created_at")?,
        })
    }
}

#[derive(Debug, Clone)]
pub(crate) struct FitRow {
    pub(crate) id: i64,
    /// The engine's `Fit`, as JSON.
    pub(crate) fit: String,
}

/// Counts a study's summary is made of.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub(crate) struct StudyStats {
    pub(crate) trials: Vec<(TrialStatus, i64)>,
    /// (τ, completed trials with that budget).
    pub(crate) completed_by_tau: Vec<(u64, i64)>,
    /// (τ, imported observations at that budget).
    pub(crate) imports_by_tau: Vec<(u64, i64)>,
}

/// What the model recommended once it held `n` observations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecommendationRow {
    pub n: usize,
    pub theta: Vec<f64>,
    pub mean: f64,
    pub std: Option<f64>,
    pub(crate) created_at: i64,
}
