//! Observations: results of a trial (one per budget, repeats answered, conflicts refused) and
//! imports without a trial (every one a new replicate).

use crate::error_code::ErrorCode;
use rusqlite::{params, Connection, OptionalExtension};
use serde::{Deserialize, Serialize};

use super::idempotency::{self, Idem, Written};
use super::rows::{theta_json, ObservationRow};
use super::trials::by_id;
use super::{Store, StoreError, StoreResult};
use crate::trial::TrialStatus;

/// One result of a trial at budget `tau`.
#[derive(Debug, Clone, PartialEq)]
pub struct ResultIn {
    /// `None`: the trial's own budget.
    pub tau: Option<u64>,
    pub y: f64,
    pub y_var: Option<f64>,
}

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
    pub observations: Vec<i64>,
    pub n: i64,
}

// The next commit groups the measurement's fields (the observe rules produce it).
#[allow(clippy::too_many_arguments)]
fn insert(
    conn: &Connection,
    study_id: i64,
    trial_id: Option<i64>,
    theta: &[f64],
    tau: u64,
    y: f64,
    y_var: Option<f64>,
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
        tau as i64,
        y,
        y_var,
        now
    ])?;
    Ok((conn.last_insert_rowid(), seq))
}

fn observe_trial(
    conn: &Connection,
    study_id: i64,
    trial_id: i64,
    results: Vec<ResultIn>,
    idem: Option<Idem<ObserveResult>>,
    now: i64,
) -> StoreResult<Written<ObserveResult>> {
    if let Some(answer) = idempotency::replayed(conn, idem.as_ref(), now)? {
        return Ok(Written::Replay(answer));
    }
    let trial = by_id(conn, trial_id, now)?;
    if trial.study_id != study_id {
        return Err(StoreError::NotFound {
            code: ErrorCode::TrialNotFound,
            message: format!("trial {trial_id} belongs to another study"),
        });
    }
    let mut ids = Vec::with_capacity(results.len());
    let mut last_new = None;
    let mut first_seq = 0;
    let results: Vec<(u64, &ResultIn)> = results
        .iter()
        .map(|r| (r.tau.unwrap_or(trial.tau), r))
        .collect();
    for (i, (tau, _)) in results.iter().enumerate() {
        if results[..i].iter().any(|(earlier, _)| earlier == tau) {
            return Err(StoreError::Invalid {
                code: ErrorCode::DuplicateTau,
                message: format!("two results for tau = {tau}"),
            });
        }
    }
    for &(tau, r) in &results {
        if tau > trial.tau {
            return Err(StoreError::Invalid {
                code: ErrorCode::TauAboveTrial,
                message: format!(
                    "a result for tau = {tau} is above the trial's budget {}",
                    trial.tau
                ),
            });
        }
        let existing: Option<(i64, i64, f64, Option<f64>)> = conn
            .prepare_cached(
                "SELECT id, seq, y, y_var FROM observations WHERE trial_id = ? AND tau = ?",
            )?
            .query_row(params![trial_id, tau as i64], |row| {
                Ok((row.get(0)?, row.get(1)?, row.get(2)?, row.get(3)?))
            })
            .optional()?;
        match existing {
            Some((id, seq, y, y_var)) => {
                if y != r.y || y_var != r.y_var {
                    return Err(StoreError::Conflict {
                        code: ErrorCode::ConflictingResult,
                        message: format!(
                            "trial {trial_id} already has y = {y}{} at tau = {tau}",
                            y_var.map_or(String::new(), |v| format!(", y_var = {v}")),
                        ),
                    });
                }
                ids.push(id);
                first_seq = first_seq.max(seq);
            }
            None => {
                let (id, seq) = insert(
                    conn,
                    study_id,
                    Some(trial_id),
                    &trial.theta,
                    tau,
                    r.y,
                    r.y_var,
                    now,
                )?;
                ids.push(id);
                last_new = Some(seq);
            }
        }
    }
    let reached_budget = results.iter().any(|(tau, _)| *tau == trial.tau);
    if reached_budget && trial.status != TrialStatus::Complete {
        conn.prepare_cached(
            "UPDATE trials SET state = 'complete', lease_expires_at = NULL, updated_at = ?
             WHERE id = ?",
        )?
        .execute(params![now, trial_id])?;
    }
    // A pure repeat answers the count of its first post, so the answer is the same.
    let result = ObserveResult {
        observations: ids,
        n: last_new.unwrap_or(first_seq),
    };
    idempotency::record(conn, idem, &result, now)?;
    Ok(Written::Fresh(result))
}

fn import(
    conn: &Connection,
    study_id: i64,
    obs: Import,
    idem: Option<Idem<ObserveResult>>,
    now: i64,
) -> StoreResult<Written<ObserveResult>> {
    if let Some(answer) = idempotency::replayed(conn, idem.as_ref(), now)? {
        return Ok(Written::Replay(answer));
    }
    // `insert` refuses a deleted study itself.
    let (id, n) = insert(
        conn, study_id, None, &obs.theta, obs.tau, obs.y, obs.y_var, now,
    )?;
    let result = ObserveResult {
        observations: vec![id],
        n,
    };
    idempotency::record(conn, idem, &result, now)?;
    Ok(Written::Fresh(result))
}

impl Store {
    pub async fn observe_trial(
        &self,
        study_id: i64,
        trial_id: i64,
        results: Vec<ResultIn>,
        idem: Option<Idem<ObserveResult>>,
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
        idem: Option<Idem<ObserveResult>>,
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
    pub async fn results_of(&self, trial_ids: &[i64]) -> StoreResult<Vec<ObservationRow>> {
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
