//! Studies: creation (identical repeats are answered, conflicting ones refused), lookup,
//! summary counts and deletion with the whole history.

use crate::error_code::ErrorCode;
use rusqlite::{params, Connection, ToSql};
use sqlx::query::Query;
use sqlx::sqlite::{Sqlite, SqliteArguments};
use sqlx::SqliteConnection;

use serde::{Deserialize, Serialize};

use super::idempotency::{self, IdemKey, Written};
use super::rows::{Column, Columns, StudyRow, StudyStats};
use super::{Store, StoreError, StoreResult};
use crate::trial::TrialStatus;

/// The study, and whether this request created it (201) or found it identical (200).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct StudyCreated {
    pub(crate) study: StudyRow,
    pub(crate) created: bool,
    pub(crate) stats: StudyStats,
}

/// A study's columns, in the order `StudyRow` reads them by name.
macro_rules! study_columns {
    () => {
        "SELECT id, name, spec, n_observations, created_at FROM studies"
    };
}

const BY_NAME: &str = concat!(study_columns!(), " WHERE name = ?");

fn by_name(conn: &Connection, name: &str) -> StoreResult<Option<StudyRow>> {
    let mut stmt = conn.prepare_cached(BY_NAME)?;
    let mut rows = stmt.query([name])?;
    rows.next()?.map(StudyRow::from_row).transpose()
}

fn create(
    conn: &Connection,
    name: String,
    spec: String,
    idem: Option<IdemKey>,
    now: i64,
) -> StoreResult<Written<StudyCreated>> {
    if let Some(replay) = idempotency::replayed(conn, idem.as_ref(), now)? {
        return Ok(replay);
    }
    let created = match by_name(conn, &name)? {
        Some(study) if study.spec == spec => StudyCreated {
            stats: stats(conn, study.id, now)?,
            study,
            created: false,
        },
        Some(_) => {
            return Err(StoreError::Conflict {
                code: ErrorCode::StudyExists,
                message: format!("a study named {name:?} exists with another specification"),
            })
        }
        None => {
            let created_at = now;
            conn.prepare_cached("INSERT INTO studies (name, spec, created_at) VALUES (?, ?, ?)")?
                .execute(params![name, spec, created_at])?;
            StudyCreated {
                study: StudyRow {
                    id: conn.last_insert_rowid(),
                    name,
                    spec,
                    n_observations: 0,
                    created_at,
                },
                created: true,
                stats: StudyStats::default(),
            }
        }
    };
    idempotency::record(conn, idem, &created, now)?;
    Ok(Written::Fresh(created))
}

impl Store {
    /// Creates the study, or answers the existing one when its spec is identical.
    pub(crate) async fn create_study(
        &self,
        name: String,
        spec: String,
        idem: Option<IdemKey>,
    ) -> StoreResult<Written<StudyCreated>> {
        let now = self.now();
        self.writer
            .run(move |c| create(c, name, spec, idem, now))
            .await
    }

    pub async fn study(&self, name: &str) -> StoreResult<Option<StudyRow>> {
        let row = sqlx::query(BY_NAME)
            .bind(name)
            .fetch_optional(&self.reads)
            .await?;
        row.as_ref().map(StudyRow::from_row).transpose()
    }

    pub(crate) async fn studies(&self) -> StoreResult<Vec<StudyRow>> {
        let rows = sqlx::query(concat!(study_columns!(), " ORDER BY name"))
            .fetch_all(&self.reads)
            .await?;
        rows.iter().map(StudyRow::from_row).collect()
    }

    /// Removes the study and, by cascade, its trials, observations and fits.
    pub(crate) async fn delete_study(&self, name: String) -> StoreResult<bool> {
        self.writer
            .run(move |c| Ok(c.execute("DELETE FROM studies WHERE name = ?", [name])? > 0))
            .await
    }

    pub(crate) async fn study_stats(&self, study_id: i64) -> StoreResult<StudyStats> {
        let mut conn = self.reads.acquire().await?;
        let by_status = pool_counts(
            &mut conn,
            sqlx::query(BY_STATUS).bind(study_id).bind(self.now()),
        )
        .await?;
        let completed =
            pool_counts(&mut conn, sqlx::query(COMPLETED_BY_TAU).bind(study_id)).await?;
        let imports = pool_counts(&mut conn, sqlx::query(IMPORTS_BY_TAU).bind(study_id)).await?;
        Ok(StudyStats::from_counts(by_status, completed, imports))
    }
}

// A study's summary is counted by these queries, each giving (k, n) rows.
const BY_STATUS: &str = "SELECT CASE WHEN state = 'pending' AND lease_expires_at <= ?2
        THEN 'expired' ELSE state END AS k, COUNT(*) AS n
    FROM trials WHERE study_id = ?1 GROUP BY k";
const COMPLETED_BY_TAU: &str = "SELECT tau AS k, COUNT(*) AS n FROM trials
    WHERE study_id = ? AND state = 'complete' GROUP BY tau";
const IMPORTS_BY_TAU: &str = "SELECT tau AS k, COUNT(*) AS n FROM observations
    WHERE study_id = ? AND trial_id IS NULL GROUP BY tau";

fn count<K: Column>(row: &impl Columns) -> StoreResult<(K, i64)> {
    Ok((row.get("k")?, row.get("n")?))
}

async fn pool_counts<'q, K: Column>(
    conn: &mut SqliteConnection,
    query: Query<'q, Sqlite, SqliteArguments<'q>>,
) -> StoreResult<Vec<(K, i64)>> {
    let rows = query.fetch_all(conn).await?;
    rows.iter().map(count).collect()
}

fn writer_counts<K: Column>(
    conn: &Connection,
    sql: &str,
    params: &[&dyn ToSql],
) -> StoreResult<Vec<(K, i64)>> {
    let mut stmt = conn.prepare_cached(sql)?;
    let mut rows = stmt.query(params)?;
    let mut counts = Vec::new();
    while let Some(row) = rows.next()? {
        counts.push(count(row)?);
    }
    Ok(counts)
}

/// The summary, counted inside the writing transaction.
fn stats(conn: &Connection, study_id: i64, now: i64) -> StoreResult<StudyStats> {
    Ok(StudyStats::from_counts(
        writer_counts(conn, BY_STATUS, params![study_id, now])?,
        writer_counts(conn, COMPLETED_BY_TAU, params![study_id])?,
        writer_counts(conn, IMPORTS_BY_TAU, params![study_id])?,
    ))
}

impl StudyStats {
    /// Budgets are stored as i64 bit patterns of the u64 (`tau as i64`), so they come back
    /// with `as u64`.
    fn from_counts(
        by_status: Vec<(String, i64)>,
        completed: Vec<(i64, i64)>,
        imports: Vec<(i64, i64)>,
    ) -> StudyStats {
        let by_tau =
            |counts: Vec<(i64, i64)>| counts.into_iter().map(|(tau, n)| (tau as u64, n)).collect();
        StudyStats {
            trials: by_status
                .into_iter()
                .filter_map(|(status, n)| {
                    let status = TrialStatus::ALL
                        .into_iter()
                        .find(|s| s.as_str() == status)?;
                    Some((status, n))
                })
                .collect(),
            completed_by_tau: by_tau(completed),
            imports_by_tau: by_tau(imports),
        }
    }
}
