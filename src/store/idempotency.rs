//! Idempotency-Key answers, stored in the same transaction as the effect they answer.

use serde::{Deserialize, Serialize};
use sqlx::{Row, SqliteConnection};

use super::rows::now_ms;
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
        code: "idempotency_key_reused",
        message: format!(
            "Idempotency-Key {:?} was already used on {} with a different body",
            key.key, key.route
        ),
    }
}

async fn lookup<'e, E>(executor: E, key: &IdemKey) -> StoreResult<Option<Answer>>
where
    E: sqlx::SqliteExecutor<'e>,
{
    let row = sqlx::query(
        "SELECT request, status, response FROM idempotency
         WHERE route = ? AND key = ? AND created_at > ?",
    )
    .bind(key.route)
    .bind(&key.key)
    .bind(now_ms() - KEEP_MS)
    .fetch_optional(executor)
    .await?;
    let Some(row) = row else { return Ok(None) };
    let request: String = row.try_get("request")?;
    if request != key.request {
        return Err(reused(key));
    }
    let status: i64 = row.try_get("status")?;
    Ok(Some(Answer {
        status: status as u16,
        body: row.try_get("response")?,
    }))
}

/// The answer already stored under this key, checked inside the writing transaction.
pub(super) async fn replayed<T>(
    conn: &mut SqliteConnection,
    idem: Option<&Idem<T>>,
) -> StoreResult<Option<Answer>> {
    match idem {
        Some(idem) => lookup(conn, &idem.key).await,
        None => Ok(None),
    }
}

/// Stores the answer of a fresh effect, in the effect's transaction.
pub(super) async fn record<T>(
    conn: &mut SqliteConnection,
    idem: Option<Idem<T>>,
    value: &T,
) -> StoreResult<()> {
    let Some(idem) = idem else { return Ok(()) };
    let answer = (idem.render)(value);
    sqlx::query(
        "INSERT OR REPLACE INTO idempotency (route, key, request, status, response, created_at)
         VALUES (?, ?, ?, ?, ?, ?)",
    )
    .bind(idem.key.route)
    .bind(&idem.key.key)
    .bind(&idem.key.request)
    .bind(answer.status as i64)
    .bind(&answer.body)
    .bind(now_ms())
    .execute(conn)
    .await?;
    Ok(())
}

pub(super) async fn purge(conn: &mut SqliteConnection, before: i64) -> StoreResult<u64> {
    let done = sqlx::query("DELETE FROM idempotency WHERE created_at <= ?")
        .bind(before)
        .execute(conn)
        .await?;
    Ok(done.rows_affected())
}

impl Store {
    /// The stored answer for this key, if any (409 when the body differs).
    pub async fn idempotent_answer(&self, key: &IdemKey) -> StoreResult<Option<Answer>> {
        lookup(&self.reads, key).await
    }
}
