//! One study's rows as a document, and the document back into rows under a name: moving a
//! study between servers. The document holds the columns as stored, JSON columns (spec, θ,
//! fits) as the JSON they hold, so it follows whatever those columns come to contain. It never
//! holds anything from outside the study's own tables (no tokens, no idempotency keys).

use std::collections::HashMap;

use rusqlite::{params, Connection};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use sqlx::Row;

use super::{Store, StoreError, StoreResult};
use crate::error_code::ErrorCode;

/// What `format` says in every export document.
pub(crate) const FORMAT: &str = "besd-study";
/// The version of the document this server writes and reads.
pub(crate) const VERSION: u64 = 1;

/// A study as its rows: the export document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct StudyExport {
    pub(crate) format: String,
    pub(crate) version: u64,
    pub(crate) name: String,
    /// The creation request with its defaults, as stored.
    pub(crate) spec: Value,
    pub(crate) created_at: i64,
    pub(crate) trials: Vec<TrialExport>,
    /// In id order; `seq` is the study's count right after each one.
    pub(crate) observations: Vec<ObservationExport>,
    /// In the order they were made.
    pub(crate) fits: Vec<FitExport>,
    pub(crate) recommendations: Vec<RecommendationExport>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct TrialExport {
    /// The id on the exporting server; observations refer to it.
    pub(crate) id: i64,
    pub(crate) theta: Value,
    pub(crate) tau: u64,
    /// As stored: queued, pending, complete, abandoned or failed.
    pub(crate) state: String,
    pub(crate) phase: String,
    pub(crate) acquisition: Option<f64>,
    pub(crate) tag: Option<String>,
    pub(crate) worker: Option<String>,
    pub(crate) lease_seconds: i64,
    pub(crate) lease_expires_at: Option<i64>,
    pub(crate) reason: Option<String>,
    pub(crate) created_at: i64,
    pub(crate) updated_at: i64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ObservationExport {
    pub(crate) id: i64,
    /// The trial's id in this document; none for an import without a trial.
    pub(crate) trial: Option<i64>,
    pub(crate) seq: i64,
    pub(crate) theta: Value,
    pub(crate) tau: u64,
    pub(crate) y: f64,
    pub(crate) y_var: Option<f64>,
    pub(crate) created_at: i64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct FitExport {
    pub(crate) fit: Value,
    pub(crate) fitted_at: i64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RecommendationExport {
    pub(crate) n: i64,
    pub(crate) theta: Value,
    pub(crate) mean: f64,
    pub(crate) std: Option<f64>,
    pub(crate) created_at: i64,
}

fn json(text: &str, what: &str) -> StoreResult<Value> {
    serde_json::from_str(text).map_err(|e| StoreError::Unavailable(format!("corrupt {what}: {e}")))
}

fn text(value: &Value) -> String {
    serde_json::to_string(value).expect("JSON values serialise")
}

impl Store {
    /// The study's rows, read in one transaction (a consistent moment of it), or `None`.
    pub(crate) async fn export_study(&self, name: &str) -> StoreResult<Option<StudyExport>> {
        let mut tx = self.reads.begin().await?;
        let Some(study) = sqlx::query("SELECT id, spec, created_at FROM studies WHERE name = ?")
            .bind(name)
            .fetch_optional(&mut *tx)
            .await?
        else {
            return Ok(None);
        };
        let id: i64 = study.try_get("id")?;
        let trials = sqlx::query(
            "SELECT id, theta, tau, state, phase, acquisition, tag, worker, lease_seconds,
             lease_expires_at, reason, created_at, updated_at FROM trials
             WHERE study_id = ? ORDER BY id",
        )
        .bind(id)
        .fetch_all(&mut *tx)
        .await?
        .iter()
        .map(|r| {
            Ok(TrialExport {
                id: r.try_get("id")?,
                theta: json(&r.try_get::<String, _>("theta")?, "theta")?,
                tau: r.try_get::<i64, _>("tau")? as u64,
                state: r.try_get("state")?,
                phase: r.try_get("phase")?,
                acquisition: r.try_get("acquisition")?,
                tag: r.try_get("tag")?,
                worker: r.try_get("worker")?,
                lease_seconds: r.try_get("lease_seconds")?,
                lease_expires_at: r.try_get("lease_expires_at")?,
                reason: r.try_get("reason")?,
                created_at: r.try_get("created_at")?,
                updated_at: r.try_get("updated_at")?,
            })
        })
        .collect::<StoreResult<Vec<_>>>()?;
        let observations = sqlx::query(
            "SELECT id, trial_id, seq, theta, tau, y, y_var, created_at FROM observations
             WHERE study_id = ? ORDER BY id",
        )
        .bind(id)
        .fetch_all(&mut *tx)
        .await?
        .iter()
        .map(|r| {
            Ok(ObservationExport {
                id: r.try_get("id")?,
                trial: r.try_get("trial_id")?,
                seq: r.try_get("seq")?,
                theta: json(&r.try_get::<String, _>("theta")?, "theta")?,
                tau: r.try_get::<i64, _>("tau")? as u64,
                y: r.try_get("y")?,
                y_var: r.try_get("y_var")?,
                created_at: r.try_get("created_at")?,
            })
        })
        .collect::<StoreResult<Vec<_>>>()?;
        let fits = sqlx::query("SELECT fit, fitted_at FROM fits WHERE study_id = ? ORDER BY id")
            .bind(id)
            .fetch_all(&mut *tx)
            .await?
            .iter()
            .map(|r| {
                Ok(FitExport {
                    fit: json(&r.try_get::<String, _>("fit")?, "fit")?,
                    fitted_at: r.try_get("fitted_at")?,
                })
            })
            .collect::<StoreResult<Vec<_>>>()?;
        let recommendations = sqlx::query(
            "SELECT n, theta, mean, std, created_at FROM recommendations
             WHERE study_id = ? ORDER BY id",
        )
        .bind(id)
        .fetch_all(&mut *tx)
        .await?
        .iter()
        .map(|r| {
            Ok(RecommendationExport {
                n: r.try_get("n")?,
                theta: json(&r.try_get::<String, _>("theta")?, "theta")?,
                mean: r.try_get("mean")?,
                std: r.try_get("std")?,
                created_at: r.try_get("created_at")?,
            })
        })
        .collect::<StoreResult<Vec<_>>>()?;
        tx.commit().await?;
        Ok(Some(StudyExport {
            format: FORMAT.into(),
            version: VERSION,
            name: name.into(),
            spec: json(&study.try_get::<String, _>("spec")?, "spec")?,
            created_at: study.try_get("created_at")?,
            trials,
            observations,
            fits,
            recommendations,
        }))
    }

    /// Recreates a checked document as the study `name` with `spec` (its stored text), in one
    /// transaction: all of it or, when the name is taken (409), nothing.
    pub(crate) async fn import_study(
        &self,
        name: String,
        spec: String,
        doc: StudyExport,
    ) -> StoreResult<i64> {
        self.writer
            .run(move |c| import(c, &name, &spec, &doc))
            .await
    }
}

fn import(conn: &Connection, name: &str, spec: &str, doc: &StudyExport) -> StoreResult<i64> {
    let taken: bool = conn
        .prepare_cached("SELECT EXISTS (SELECT 1 FROM studies WHERE name = ?)")?
        .query_row([name], |r| r.get(0))?;
    if taken {
        return Err(StoreError::Conflict {
            code: ErrorCode::StudyExists,
            message: format!("a study named {name:?} exists: import under another ?name="),
        });
    }
    conn.prepare_cached(
        "INSERT INTO studies (name, spec, n_observations, created_at) VALUES (?, ?, ?, ?)",
    )?
    .execute(params![
        name,
        spec,
        doc.observations.len() as i64,
        doc.created_at
    ])?;
    let study = conn.last_insert_rowid();
    let mut trial_ids = HashMap::with_capacity(doc.trials.len());
    let mut insert = conn.prepare_cached(
        "INSERT INTO trials (study_id, theta, tau, state, phase, acquisition, tag, worker,
         lease_seconds, lease_expires_at, reason, created_at, updated_at)
         VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
    )?;
    for t in &doc.trials {
        insert.execute(params![
            study,
            text(&t.theta),
            t.tau as i64,
            t.state,
            t.phase,
            t.acquisition,
            t.tag,
            t.worker,
            t.lease_seconds,
            t.lease_expires_at,
            t.reason,
            t.created_at,
            t.updated_at
        ])?;
        trial_ids.insert(t.id, conn.last_insert_rowid());
    }
    let mut insert = conn.prepare_cached(
        "INSERT INTO observations (study_id, trial_id, seq, theta, tau, y, y_var, created_at)
         VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
    )?;
    for o in &doc.observations {
        let trial = o.trial.map(|id| trial_ids[&id]);
        insert.execute(params![
            study,
            trial,
            o.seq,
            text(&o.theta),
            o.tau as i64,
            o.y,
            o.y_var,
            o.created_at
        ])?;
    }
    let mut insert =
        conn.prepare_cached("INSERT INTO fits (study_id, fit, fitted_at) VALUES (?, ?, ?)")?;
    for f in &doc.fits {
        insert.execute(params![study, text(&f.fit), f.fitted_at])?;
    }
    let mut insert = conn.prepare_cached(
        "INSERT INTO recommendations (study_id, n, theta, mean, std, created_at)
         VALUES (?, ?, ?, ?, ?, ?)",
    )?;
    for r in &doc.recommendations {
        insert.execute(params![
            study,
            r.n,
            text(&r.theta),
            r.mean,
            r.std,
            r.created_at
        ])?;
    }
    Ok(study)
}
