//! Studies: creation (identical repeats are answered, conflicting ones refused), lookup,
//! summary counts and deletion with the whole history.

use sqlx::{Row, SqliteConnection};

use super::idempotency::{self, Idem, Written};
use super::rows::{now_ms, StudyRow, StudyStats, TrialStatus};
use super::{Store, StoreError, StoreResult};

/// The study, and whether this request created it (201) or found it identical (200).
#[derive(Debug, Clone)]
pub struct StudyCreated {
    pub study: StudyRow,
    pub created: bool,
    pub stats: StudyStats,
}

const COLUMNS: &str = "id, name, spec, n_observations, created_at";

async fn by_name<'e, E: sqlx::SqliteExecutor<'e>>(
    executor: E,
    name: &str,
) -> StoreResult<Option<StudyRow>> {
    let row = sqlx::query(&format!("SELECT {COLUMNS} FROM studies WHERE name = ?"))
        .bind(name)
        .fetch_optional(executor)
        .await?;
    row.as_ref().map(StudyRow::from_row).transpose()
}

async fn create(
    conn: &mut SqliteConnection,
    name: String,
    spec: String,
    idem: Option<Idem<StudyCreated>>,
) -> StoreResult<Written<StudyCreated>> {
    if let Some(answer) = idempotency::replayed(conn, idem.as_ref()).await? {
        return Ok(Written::Replay(answer));
    }
    let created = match by_name(&mut *conn, &name).await? {
        Some(study) if study.spec == spec => StudyCreated {
            stats: stats(conn, study.id).await?,
            study,
            created: false,
        },
        Some(_) => {
            return Err(StoreError::Conflict {
                code: "study_exists",
                message: format!("a study named {name:?} exists with another specification"),
            })
        }
        None => {
            let created_at = now_ms();
            let id = sqlx::query("INSERT INTO studies (name, spec, created_at) VALUES (?, ?, ?)")
                .bind(&name)
                .bind(&spec)
                .bind(created_at)
                .execute(&mut *conn)
                .await?
                .last_insert_rowid();
            StudyCreated {
                study: StudyRow {
                    id,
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
    idempotency::record(conn, idem, &created).await?;
    Ok(Written::Fresh(created))
}

impl Store {
    /// Creates the study, or answers the existing one when its spec is identical.
    pub async fn create_study(
        &self,
        name: String,
        spec: String,
        idem: Option<Idem<StudyCreated>>,
    ) -> StoreResult<Written<StudyCreated>> {
        self.writer
            .run(move |c| Box::pin(create(c, name, spec, idem)))
            .await
    }

    pub async fn study(&self, name: &str) -> StoreResult<Option<StudyRow>> {
        by_name(&self.reads, name).await
    }

    pub async fn studies(&self) -> StoreResult<Vec<StudyRow>> {
        let rows = sqlx::query(&format!("SELECT {COLUMNS} FROM studies ORDER BY name"))
            .fetch_all(&self.reads)
            .await?;
        rows.iter().map(StudyRow::from_row).collect()
    }

    /// Removes the study and, by cascade, its trials, observations and fits.
    pub async fn delete_study(&self, name: String) -> StoreResult<bool> {
        self.writer
            .run(move |c| {
                Box::pin(async move {
                    let done = sqlx::query("DELETE FROM studies WHERE name = ?")
                        .bind(&name)
                        .execute(c)
                        .await?;
                    Ok(done.rows_affected() > 0)
                })
            })
            .await
    }

    pub async fn study_stats(&self, study_id: i64) -> StoreResult<StudyStats> {
        let mut conn = self.reads.acquire().await?;
        stats(&mut conn, study_id).await
    }
}

async fn stats(conn: &mut SqliteConnection, study_id: i64) -> StoreResult<StudyStats> {
    let rows = sqlx::query(
        "SELECT CASE WHEN state = 'pending' AND lease_expires_at <= ? THEN 'expired'
                     ELSE state END AS status, COUNT(*) AS n
         FROM trials WHERE study_id = ? GROUP BY status",
    )
    .bind(now_ms())
    .bind(study_id)
    .fetch_all(&mut *conn)
    .await?;
    let mut trials = Vec::new();
    for row in rows {
        let status: String = row.try_get("status")?;
        let n: i64 = row.try_get("n")?;
        if let Some(s) = TrialStatus::ALL.into_iter().find(|s| s.as_str() == status) {
            trials.push((s, n));
        }
    }
    Ok(StudyStats {
        trials,
        completed_by_tau: by_tau(
            conn,
            study_id,
            "SELECT tau, COUNT(*) AS n FROM trials
             WHERE study_id = ? AND state = 'complete' GROUP BY tau",
        )
        .await?,
        imports_by_tau: by_tau(
            conn,
            study_id,
            "SELECT tau, COUNT(*) AS n FROM observations
             WHERE study_id = ? AND trial_id IS NULL GROUP BY tau",
        )
        .await?,
    })
}

async fn by_tau(
    conn: &mut SqliteConnection,
    study_id: i64,
    sql: &'static str,
) -> StoreResult<Vec<(u64, i64)>> {
    let rows = sqlx::query(sql).bind(study_id).fetch_all(conn).await?;
    rows.iter()
        .map(|row| {
            let tau: i64 = row.try_get("tau")?;
            Ok((tau as u64, row.try_get::<i64, _>("n")?))
        })
        .collect()
}
