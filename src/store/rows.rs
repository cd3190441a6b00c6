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
    pub name: String,
    /// The canonical JSON of the study's specification (the server owns its meaning).
    pub spec: String,
    pub n_observations: i64,
    pub created_at: i64,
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
pub struct TrialRow {
    pub id: i64,
    pub study_id: i64,
    /// The study's name.
    pub study: String,
    pub theta: Vec<f64>,
    pub tau: u64,
    pub status: TrialStatus,
    pub phase: TrialPhase,
    pub acquisition: Option<f64>,
    pub tag: Option<String>,
    pub worker: Option<String>,
    pub lease_seconds: i64,
    pub lease_expires_at: Option<i64>,
    pub reason: Option<String>,
    pub created_at: i64,
    pub updated_at: i64,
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
    pub id: i64,
    pub trial_id: Option<i64>,
    /// The study's observation count right after this one was stored.
    pub seq: i64,
    pub theta: Vec<f64>,
    pub tau: u64,
    pub y: f64,
    pub y_var: Option<f64>,
    /// The tag of the trial it answers (for the engine), `None` for imports.
    pub tag: Option<String>,
    pub created_at: i64,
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
pub struct FitRow {
    pub id: i64,
    /// The engine's `Fit`, as JSON.
    pub fit: String,
    pub fitted_at: i64,
}

/// Counts a study's summary is made of.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct StudyStats {
    pub trials: Vec<(TrialStatus, i64)>,
    /// (τ, completed trials with that budget).
    pub completed_by_tau: Vec<(u64, i64)>,
    /// (τ, imported observations at that budget).
    pub imports_by_tau: Vec<(u64, i64)>,
}

/// What the model recommended once it held `n` observations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecommendationRow {
    pub n: usize,
    pub theta: Vec<f64>,
    pub mean: f64,
    pub std: Option<f64>,
    pub created_at: i64,
}
