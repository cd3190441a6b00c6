//! Observations: results of a trial (one per budget, repeats answered, conflicts refused) and
//! imports without a trial (every one a new replicate).

use crate::error_code::ErrorCode;
use rusqlite::{params, Connection, OptionalExtension};
use serde::{Deserialize, Serialize};

use super::idempotency::{self, IdemKey, Written};
use super::rows::{theta_json, ObservationRow};
use super::trials::by_id;
use super::{Store, StoreError, StoreResult};
use crate::trial::observe_rules::{
    self, Measurement, ObservedTrial, Outcome, Recorded, Refusal, ResultIn,
};

/// An observation from outside any trial (lab history).
#[derive(Debug, Clone)]
pub struct Import {
    pub theta: Vec<f64>,
    pub tau: u64,
    pub y: f64,
    pub y_var: Option<f64>,
}

/// The ids of the observations a post stands for, and the study's count when it was stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObserveResult {
    pub(crate) observations: Vec<i64>,
    pub(crate) n: i64,
}

/// Stores one observation and counts it in its study: its id and the study's new count.
fn insert(
    conn: &Connection,
    study_id: i64,
    trial_id: Option<i64>,
    theta: &[f64],
    m: Measurement,
    now: i64,
) -> StoreResult<(i64, i64)> {
    let seq: i64 = conn
        .prepare_cached(
            "UPDATE studies SET n_observations = n_observations + 1 WHERE id = ?
             RETURNING n_observations",
        )?
        .query_row([study_id], |row| row.get(0))
        .optional()?
        .ok_or_else(|| StoreError::NotFound {
            code: ErrorCode::StudyNotFound,
            message: "the study was deleted".into(),
        })?;
    conn.prepare_cached(
        "INSERT INTO observations (study_id, trial_id, seq, theta, tau, y, y_var, created_at)
         VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
    )?
    .execute(params![
        study_id,
        trial_id,
        seq,
        theta_json(theta),
        m.tau as i64,
        m.y,
        m.y_var,
        now
    ])?;
    Ok((conn.last_insert_rowid(), seq))
}

/// The results the trial has, read inside the writing transaction.
fn recorded(conn: &Connection, trial_id: i64) -> StoreResult<Vec<Recorded>> {
    let mut stmt =
        conn.prepare_cached("SELECT id, seq, tau, y, y_var FROM observations WHERE trial_id = ?")?;
    let rows = stmt.query_map([trial_id], |row| {
        Ok(Recorded {
            id: row.get(0)?,
            seq: row.get(1)?,
            measurement: Measurement {
                tau: row.get::<_, i64>(2)? as u64,
                y: row.get(3)?,
                y_var: row.get(4)?,
            },
        })
    })?;
    Ok(rows.collect::<Result<_, _>>()?)
}

fn refused(refusal: Refusal) -> StoreError {
    let (code, message) = (refusal.code(), refusal.to_string());
    if refusal.is_conflict() {
        StoreError::Conflict { code, message }
    } else {
        StoreError::Invalid { code, message }
    }
}

fn observe_trial(
    conn: &Connection,
    study_id: i64,
    trial_id: i64,
    results: Vec<ResultIn>,
    idem: Option<IdemKey>,
    now: i64,
) -> StoreResult<Written<ObserveResult>> {
    if let Some(replay) = idempotency::replayed(conn, idem.as_ref(), now)? {
        return Ok(replay);
    }
    let trial = by_id(conn, trial_id, now)?;
    if trial.study_id != study_id {
        return Err(StoreError::NotFound {
            code: ErrorCode::TrialNotFound,
            message: format!("trial {trial_id} belongs to another study"),
        });
    }
    let recorded = recorded(conn, trial_id)?;
    let observed = ObservedTrial {
        id: trial_id,
        status: trial.status,
        tau: trial.tau,
        recorded: &recorded,
    };
    let plan = observe_rules::decide(observed, &results).map_err(refused)?;
    let mut ids = Vec::with_capacity(plan.outcomes.len());
    let mut new_seqs = Vec::new();
    for outcome in &plan.outcomes {
        match *outcome {
            Outcome::Known { id, .. } => ids.push(id),
            Outcome::New(m) => {
                let (id, seq) = insert(conn, study_id, Some(trial_id), &trial.theta, m, now)?;
                ids.push(id);
                new_seqs.push(seq);
            }
        }
    }
    if plan.completes {
        conn.prepare_cached(
            "UPDATE trials SET state = 'complete', lease_expires_at = NULL, updated_at = ?
             WHERE id = ?",
        )?
        .execute(params![now, trial_id])?;
    }
    let result = ObserveResult {
        observations: ids,
        n: plan.answer_count(&new_seqs),
    };
    idempotency::record(conn, idem, &result, now)?;
    Ok(Written::Fresh(result))
}

fn import(
    conn: &Connection,
    study_id: i64,
    obs: Import,
    idem: Option<IdemKey>,
    now: i64,
) -> StoreResult<Written<ObserveResult>> {
    if let Some(replay) = idempotency::replayed(conn, idem.as_ref(), now)? {
        return Ok(replay);
    }
    // `insert` refuses a deleted study itself.
    let measurement = Measurement {
        tau: obs.tau,
        y: obs.y,
        y_var: obs.y_var,
    };
    let (id, n) = insert(conn, study_id, None, &obs.theta, measurement, now)?;
    let result = ObserveResult {
        observations: vec![id],
        n,
    };
    idempotency::record(conn, idem, &result, now)?;
    Ok(Written::Fresh(result))
}

impl Store {
    pub(crate) async fn observe_trial(
        &self,
        study_id: i64,
        trial_id: i64,
        results: Vec<ResultIn>,
        idem: Option<IdemKey>,
    ) -> StoreResult<Written<ObserveResult>> {
        let now = self.now();
        self.writer
            .run(move |c| observe_trial(c, study_id, trial_id, results, idem, now))
            .await
    }

    pub async fn import(
        &self,
        study_id: i64,
        obs: Import,
        idem: Option<IdemKey>,
    ) -> StoreResult<Written<ObserveResult>> {
        let now = self.now();
        self.writer
            .run(move |c| import(c, study_id, obs, idem, now))
            .await
    }

    /// The history in id order, after `after`, at most `limit`, with each trial's tag.
    pub async fn observations(
        &self,
        study_id: i64,
        after: Option<i64>,
        limit: i64,
    ) -> StoreResult<Vec<ObservationRow>> {
        let rows = sqlx::query(
            "SELECT o.id, o.trial_id, o.seq, o.theta, o.tau, o.y, o.y_var, o.created_at, t.tag
             FROM observations o LEFT JOIN trials t ON t.id = o.trial_id
             WHERE o.study_id = ? AND o.id > ? ORDER BY o.id LIMIT ?",
        )
        .bind(study_id)
        .bind(after.unwrap_or(0))
        .bind(limit)
        .fetch_all(&self.reads)
        .await?;
        rows.iter().map(ObservationRow::from_row).collect()
    }

    /// The results of the given trials, by trial then budget.
    pub(crate) async fn results_of(&self, trial_ids: &[i64]) -> StoreResult<Vec<ObservationRow>> {
        if trial_ids.is_empty() {
            return Ok(Vec::new());
        }
        let ids = serde_json::to_string(trial_ids).expect("integers serialise");
        let rows = sqlx::query(
            "SELECT o.id, o.trial_id, o.seq, o.theta, o.tau, o.y, o.y_var, o.created_at, t.tag
             FROM observations o JOIN trials t ON t.id = o.trial_id
             WHERE o.trial_id IN (SELECT value FROM json_each(?)) ORDER BY o.trial_id, o.tau",
        )
        .bind(ids)
        .fetch_all(&self.reads)
        .await?;
        rows.iter().map(ObservationRow::from_row).collect()
    }
}
