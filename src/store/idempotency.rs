//! Idempotency-Key answers, stored in the same transaction as the effect they answer.

use crate::error_code::ErrorCode;
use rusqlite::{params, Connection};
use serde::{Deserialize, Serialize};

use super::rows::Columns;
use super::{Store, StoreError, StoreResult};

/// Answers are kept this long (24 h).
pub const KEEP_MS: i64 = 24 * 3600 * 1000;

/// A request's key, scoped to its route, with the canonical JSON of its body.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct IdemKey {
    pub route: &'static str,
    pub key: String,
    pub request: String,
}

/// The HTTP answer a request got: status and JSON body.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Answer {
    pub status: u16,
    pub body: String,
}

/// A key and how to render the answer of a fresh effect, so that the answer can be stored
/// before the transaction commits.
pub struct Idem<T> {
    pub key: IdemKey,
    pub render: Box<dyn FnOnce(&T) -> Answer + Send + Sync>,
}

/// The effect happened now, or had already happened under this key.
#[derive(Debug)]
pub enum Written<T> {
    Fresh(T),
    Replay(Answer),
}

fn reused(key: &IdemKey) -> StoreError {
    StoreError::Conflict {
        code: ErrorCode::IdempotencyKeyReused,
        message: format!(
            "Idempotency-Key {:?} was already used on {} with a different body",
            key.key, key.route
        ),
    }
}

const LOOKUP: &str = "SELECT request, status, response FROM idempotency
    WHERE route = ? AND key = ? AND created_at > ?";

/// The stored answer in `row`, if the request is the same one.
fn answer_in(row: &impl Columns, key: &IdemKey) -> StoreResult<Answer> {
    if row.get::<String>("request")? != key.request {
        return Err(reused(key));
    }
    Ok(Answer {
        status: row.get::<i64>("status")? as u16,
        body: row.get("response")?,
    })
}

/// The answer already stored under this key, checked inside the writing transaction.
pub(super) fn replayed<T>(
    conn: &Connection,
    idem: Option<&Idem<T>>,
    now: i64,
) -> StoreResult<Option<Answer>> {
    let Some(Idem { key, .. }) = idem else {
        return Ok(None);
    };
    let mut stmt = conn.prepare_cached(LOOKUP)?;
    let mut rows = stmt.query(params![key.route, key.key, now - KEEP_MS])?;
    rows.next()?.map(|row| answer_in(row, key)).transpose()
}

/// Stores the answer of a fresh effect, in the effect's transaction.
pub(super) fn record<T>(
    conn: &Connection,
    idem: Option<Idem<T>>,
    value: &T,
    now: i64,
) -> StoreResult<()> {
    let Some(idem) = idem else { return Ok(()) };
    let answer = (idem.render)(value);
    conn.prepare_cached(
        "INSERT OR REPLACE INTO idempotency (route, key, request, status, response, created_at)
         VALUES (?, ?, ?, ?, ?, ?)",
    )?
    .execute(params![
        idem.key.route,
        idem.key.key,
        idem.key.request,
        answer.status,
        answer.body,
        now
    ])?;
    Ok(())
}

pub(super) fn purge(conn: &Connection, before: i64) -> StoreResult<u64> {
    let deleted = conn.execute("DELETE FROM idempotency WHERE created_at <= ?", [before])?;
    Ok(deleted as u64)
}

impl Store {
    /// The stored answer for this key, if any (409 when the body differs).
    pub async fn idempotent_answer(&self, key: &IdemKey) -> StoreResult<Option<Answer>> {
        let row = sqlx::query(LOOKUP)
            .bind(key.route)
            .bind(&key.key)
            .bind(self.now() - KEEP_MS)
            .fetch_optional(&self.reads)
            .await?;
        row.map(|row| answer_in(&row, key)).transpose()
    }
}
