//! Trials: handing them out with a lease, enqueueing the user's own, and the lease's end
//! (heartbeat, abandon, fail; expiry is a pending trial whose lease has passed).

use crate::error_code::ErrorCode;
use rusqlite::{params, Connection, OptionalExtension};

use super::idempotency::{self, IdemKey, Written};
use super::rows::{theta_json, TrialRow};
use super::{Store, StoreError, StoreResult};
use crate::trial::lease::{self, Lease, LeaseChange, LeaseWrite};
use crate::trial::{TrialPhase, TrialStatus};

/// A trial the engine chose.
#[derive(Debug, Clone)]
pub(crate) struct NewTrial {
    pub(crate) theta: Vec<f64>,
    pub(crate) tau: u64,
    pub(crate) phase: TrialPhase,
    pub(crate) acquisition: Option<f64>,
    pub(crate) tag: Option<String>,
}

/// One trial of a /suggest answer.
#[derive(Debug, Clone)]
pub(crate) enum Handout {
    /// A live trial the worker already holds: given back unchanged.
    Held(i64),
    /// A trial the user enqueued: leased now.
    Queued(i64),
    New(NewTrial),
}

/// Which trials a listing shows: by state, after an id, at most `limit`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TrialFilter {
    pub(crate) status: Option<TrialStatus>,
    pub(crate) after: Option<i64>,
    pub(crate) limit: i64,
}

const COLUMNS: &str = "id, study_id, theta, tau, state, phase, acquisition, tag, worker,
    lease_seconds, lease_expires_at, reason, created_at, updated_at,
    (SELECT name FROM studies WHERE studies.id = trials.study_id) AS study";

fn ensure_study(conn: &Connection, study_id: i64) -> StoreResult<()> {
    let found: Option<i64> = conn
        .prepare_cached("SELECT id FROM studies WHERE id = ?")?
        .query_row([study_id], |row| row.get(0))
        .optional()?;
    found.map(|_| ()).ok_or_else(|| StoreError::NotFound {
        code: ErrorCode::StudyNotFound,
        message: "the study was deleted".into(),
    })
}

fn no_trial(id: i64) -> StoreError {
    StoreError::NotFound {
        code: ErrorCode::TrialNotFound,
        message: format!("no trial {id}"),
    }
}

/// The trial as it stands at `now`, read inside the writing transaction.
pub(super) fn by_id(conn: &Connection, id: i64, now: i64) -> StoreResult<TrialRow> {
    let mut stmt = conn.prepare_cached(&format!("SELECT {COLUMNS} FROM trials WHERE id = ?"))?;
    let mut rows = stmt.query([id])?;
    match rows.next()? {
        Some(row) => TrialRow::from_row(row, now),
        None => Err(no_trial(id)),
    }
}

fn hand_out(
    conn: &Connection,
    study_id: i64,
    worker: Option<String>,
    lease_seconds: i64,
    items: Vec<Handout>,
    idem: Option<IdemKey>,
    now: i64,
) -> StoreResult<Written<Vec<TrialRow>>> {
    if let Some(replay) = idempotency::replayed(conn, idem.as_ref(), now)? {
        return Ok(replay);
    }
    ensure_study(conn, study_id)?;
    let expires = now + lease_seconds * 1000;
    let mut trials = Vec::with_capacity(items.len());
    for item in items {
        let id = match item {
            Handout::Held(id) => id,
            Handout::Queued(id) => {
                let leased = conn
                    .prepare_cached(
                        "UPDATE trials SET state = 'pending', worker = ?, lease_seconds = ?,
                         lease_expires_at = ?, updated_at = ? WHERE id = ? AND state = 'queued'",
                    )?
                    .execute(params![worker, lease_seconds, expires, now, id])?;
                if leased != 1 {
                    return Err(StoreError::Conflict {
                        code: ErrorCode::TrialTaken,
                        message: format!("trial {id} was handed out meanwhile; retry"),
                    });
                }
                id
            }
            Handout::New(t) => {
                conn.prepare_cached(
                    "INSERT INTO trials (study_id, theta, tau, state, phase, acquisition, tag,
                     worker, lease_seconds, lease_expires_at, created_at, updated_at)
                     VALUES (?, ?, ?, 'pending', ?, ?, ?, ?, ?, ?, ?, ?)",
                )?
                .execute(params![
                    study_id,
                    theta_json(&t.theta),
                    t.tau as i64,
                    t.phase.as_str(),
                    t.acquisition,
                    t.tag,
                    worker,
                    lease_seconds,
                    expires,
                    now,
                    now
                ])?;
                conn.last_insert_rowid()
            }
        };
        trials.push(by_id(conn, id, now)?);
    }
    idempotency::record(conn, idem, &trials, now)?;
    Ok(Written::Fresh(trials))
}

fn enqueue(
    conn: &Connection,
    study_id: i64,
    theta: Vec<f64>,
    tau: u64,
    lease_seconds: i64,
    idem: Option<IdemKey>,
    now: i64,
) -> StoreResult<Written<TrialRow>> {
    if let Some(replay) = idempotency::replayed(conn, idem.as_ref(), now)? {
        return Ok(replay);
    }
    ensure_study(conn, study_id)?;
    conn.prepare_cached(
        "INSERT INTO trials (study_id, theta, tau, state, phase, lease_seconds, created_at,
         updated_at) VALUES (?, ?, ?, 'queued', 'user', ?, ?, ?)",
    )?
    .execute(params![
        study_id,
        theta_json(&theta),
        tau as i64,
        lease_seconds,
        now,
        now
    ])?;
    let trial = by_id(conn, conn.last_insert_rowid(), now)?;
    idempotency::record(conn, idem, &trial, now)?;
    Ok(Written::Fresh(trial))
}

fn change_lease(
    conn: &Connection,
    id: i64,
    change: LeaseChange,
    now: i64,
) -> StoreResult<TrialRow> {
    let trial = by_id(conn, id, now)?;
    let held = Lease {
        trial: id,
        status: trial.status,
        lease_seconds: trial.lease_seconds,
    };
    let write = lease::change(held, change, now).map_err(|refused| StoreError::Conflict {
        code: refused.code(),
        message: refused.to_string(),
    })?;
    match write {
        LeaseWrite::Extend { expires_at } => conn
            .prepare_cached("UPDATE trials SET lease_expires_at = ?, updated_at = ? WHERE id = ?")?
            .execute(params![expires_at, now, id])?,
        LeaseWrite::Abandon => conn
            .prepare_cached(
                "UPDATE trials SET state = 'abandoned', lease_expires_at = NULL, updated_at = ?
                 WHERE id = ?",
            )?
            .execute(params![now, id])?,
        LeaseWrite::Fail { reason } => conn
            .prepare_cached(
                "UPDATE trials SET state = 'failed', reason = ?, updated_at = ? WHERE id = ?",
            )?
            .execute(params![reason, now, id])?,
    };
    by_id(conn, id, now)
}

impl Store {
    /// Leases the chosen trials to `worker` and answers them in order.
    pub(crate) async fn hand_out(
        &self,
        study_id: i64,
        worker: Option<String>,
        lease_seconds: i64,
        items: Vec<Handout>,
        idem: Option<IdemKey>,
    ) -> StoreResult<Written<Vec<TrialRow>>> {
        let now = self.now();
        self.writer
            .run(move |c| hand_out(c, study_id, worker, lease_seconds, items, idem, now))
            .await
    }

    /// Queues a trial the user chose; the next /suggest hands it out first.
    pub(crate) async fn enqueue_trial(
        &self,
        study_id: i64,
        theta: Vec<f64>,
        tau: u64,
        lease_seconds: i64,
        idem: Option<IdemKey>,
    ) -> StoreResult<Written<TrialRow>> {
        let now = self.now();
        self.writer
            .run(move |c| enqueue(c, study_id, theta, tau, lease_seconds, idem, now))
            .await
    }

    pub(crate) async fn change_lease(&self, id: i64, change: LeaseChange) -> StoreResult<TrialRow> {
        let now = self.now();
        self.writer
            .run(move |c| change_lease(c, id, change, now))
            .await
    }

    /// The name of the study a trial belongs to, if the trial exists.
    pub(crate) async fn study_of_trial(&self, id: i64) -> StoreResult<Option<String>> {
        let name = sqlx::query_scalar(
            "SELECT studies.name FROM trials JOIN studies ON studies.id = trials.study_id
             WHERE trials.id = ?",
        )
        .bind(id)
        .fetch_optional(&self.reads)
        .await?;
        Ok(name)
    }

    /// Every trial of the study in issue order (what the engine is told).
    pub(crate) async fn all_trials(&self, study_id: i64) -> StoreResult<Vec<TrialRow>> {
        self.list_trials(
            study_id,
            TrialFilter {
                status: None,
                after: None,
                limit: i64::MAX,
            },
        )
        .await
    }

    pub(crate) async fn list_trials(
        &self,
        study_id: i64,
        filter: TrialFilter,
    ) -> StoreResult<Vec<TrialRow>> {
        let now = self.now();
        let state_clause = match filter.status {
            None => "",
            Some(TrialStatus::Pending) => "AND state = 'pending' AND lease_expires_at > ?3",
            Some(TrialStatus::Expired) => "AND state = 'pending' AND lease_expires_at <= ?3",
            Some(_) => "AND state = ?4",
        };
        let rows = sqlx::query(&format!(
            "SELECT {COLUMNS} FROM trials WHERE study_id = ?1 AND id > ?2 {state_clause}
             ORDER BY id LIMIT ?5"
        ))
        .bind(study_id)
        .bind(filter.after.unwrap_or(0))
        .bind(now)
        .bind(filter.status.map(TrialStatus::as_str))
        .bind(filter.limit)
        .fetch_all(&self.reads)
        .await?;
        rows.iter().map(|r| TrialRow::from_row(r, now)).collect()
    }

    /// The worker's trials whose lease is still live, oldest first.
    pub(crate) async fn held_trials(
        &self,
        study_id: i64,
        worker: &str,
        limit: usize,
    ) -> StoreResult<Vec<TrialRow>> {
        let now = self.now();
        let rows = sqlx::query(&format!(
            "SELECT {COLUMNS} FROM trials WHERE study_id = ? AND worker = ? AND state = 'pending'
             AND lease_expires_at > ? ORDER BY id LIMIT ?"
        ))
        .bind(study_id)
        .bind(worker)
        .bind(now)
        .bind(limit as i64)
        .fetch_all(&self.reads)
        .await?;
        rows.iter().map(|r| TrialRow::from_row(r, now)).collect()
    }

    /// Trials the user enqueued and nobody holds yet, oldest first.
    pub(crate) async fn queued_trials(
        &self,
        study_id: i64,
        limit: usize,
    ) -> StoreResult<Vec<TrialRow>> {
        self.list_trials(
            study_id,
            TrialFilter {
                status: Some(TrialStatus::Queued),
                after: None,
                limit: limit as i64,
            },
        )
        .await
    }
}
