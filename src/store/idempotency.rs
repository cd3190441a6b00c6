//! Idempotency-Key records: what an effect did (its value, as JSON), stored in the same
//! transaction as the effect, so that a retry finds exactly what the first request did and the
//! HTTP layer renders both the same way after the store has answered.

use crate::error_code::ErrorCode;
use rusqlite::{params, Connection};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::rows::Columns;
use super::{Store, StoreError, StoreResult};

/// Answers are kept this long (24 h).
pub(crate) const KEEP_MS: i64 = 24 * 3600 * 1000;

/// A request's key, scoped to its route, with the canonical JSON of its body.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct IdemKey {
    pub(crate) route: &'static str,
    pub(crate) key: String,
    pub(crate) request: String,
}

/// The HTTP answer a request got: status and JSON body. Rows written before answers were
/// stored as values hold one; a replay of such a row answers it as it is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Answer {
    pub(crate) status: u16,
    pub(crate) body: String,
}

/// What a write under an Idempotency-Key did: the caller renders the answer from it, the
/// same way for a fresh effect and for a replay.
#[derive(Debug)]
pub enum Written<T> {
    /// The effect happened now.
    Fresh(T),
    /// It had already happened under this key: what it was then.
    Replay(T),
    /// It had already happened, answered by a server from before values were stored.
    Answered(Answer),
}

/// The `status` of a row whose `response` is the effect's value as JSON, rather than an
/// HTTP answer (real HTTP statuses start at 100).
const VALUE: i64 = 0;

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

/// What the stored row says happened, if the request is the same one.
fn stored_in<T: DeserializeOwned>(row: &impl Columns, key: &IdemKey) -> StoreResult<Written<T>> {
    if row.get::<String>("request")? != key.request {
        return Err(reused(key));
    }
    let status: i64 = row.get("status")?;
    let response: String = row.get("response")?;
    if status != VALUE {
        return Ok(Written::Answered(Answer {
            status: status as u16,
            body: response,
        }));
    }
    serde_json::from_str(&response)
        .map(Written::Replay)
        .map_err(|e| StoreError::Unavailable(format!("unreadable idempotency row: {e}")))
}

/// What already happened under this key, checked inside the writing transaction.
pub(super) fn replayed<T: DeserializeOwned>(
    conn: &Connection,
    key: Option<&IdemKey>,
    now: i64,
) -> StoreResult<Option<Written<T>>> {
    let Some(key) = key else {
        return Ok(None);
    };
    let mut stmt = conn.prepare_cached(LOOKUP)?;
    let mut rows = stmt.query(params![key.route, key.key, now - KEEP_MS])?;
    rows.next()?.map(|row| stored_in(row, key)).transpose()
}

/// Stores what a fresh effect did, in the effect's transaction, so that a retry finds it.
pub(super) fn record<T: Serialize>(
    conn: &Connection,
    key: Option<IdemKey>,
    value: &T,
    now: i64,
) -> StoreResult<()> {
    let Some(key) = key else { return Ok(()) };
    let value = serde_json::to_string(value)
        .map_err(|e| StoreError::Unavailable(format!("cannot store the effect: {e}")))?;
    conn.prepare_cached(
        "INSERT OR REPLACE INTO idempotency (route, key, request, status, response, created_at)
         VALUES (?, ?, ?, ?, ?, ?)",
    )?
    .execute(params![key.route, key.key, key.request, VALUE, value, now])?;
    Ok(())
}

pub(super) fn purge(conn: &Connection, before: i64) -> StoreResult<u64> {
    let deleted = conn.execute("DELETE FROM idempotency WHERE created_at <= ?", [before])?;
    Ok(deleted as u64)
}

impl Store {
    /// What already happened under this key, if anything (409 when the body differs).
    pub(crate) async fn replay<T: DeserializeOwned>(
        &self,
        key: &IdemKey,
    ) -> StoreResult<Option<Written<T>>> {
        let row = sqlx::query(LOOKUP)
            .bind(key.route)
            .bind(&key.key)
            .bind(self.now() - KEEP_MS)
            .fetch_optional(&self.reads)
            .await?;
        row.map(|row| stored_in(&row, key)).transpose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> Connection {
        let conn = Connection::open_in_memory().unwrap();
        conn.execute_batch(
            "CREATE TABLE idempotency (route TEXT NOT NULL, key TEXT NOT NULL,
             request TEXT NOT NULL, status INTEGER NOT NULL, response TEXT NOT NULL,
             created_at INTEGER NOT NULL, PRIMARY KEY (route, key));",
        )
        .unwrap();
        conn
    }

    fn key(request: &str) -> IdemKey {
        IdemKey {
            route: "POST /observe",
            key: "k1".into(),
            request: request.into(),
        }
    }

    #[test]
    fn a_retry_gets_back_the_value_the_effect_stored() {
        let conn = table();
        let first = vec![3_i64, 4];
        record(&conn, Some(key("{}")), &first, 1_000).unwrap();
        match replayed::<Vec<i64>>(&conn, Some(&key("{}")), 2_000).unwrap() {
            Some(Written::Replay(value)) => assert_eq!(value, first),
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            replayed::<Vec<i64>>(&conn, Some(&key("{\"y\":1}")), 2_000),
            Err(StoreError::Conflict {
                code: ErrorCode::IdempotencyKeyReused,
                ..
            })
        ));
        // Past its lifetime the key is forgotten.
        let later = 1_000 + KEEP_MS;
        assert!(replayed::<Vec<i64>>(&conn, Some(&key("{}")), later)
            .unwrap()
            .is_none());
        assert!(replayed::<Vec<i64>>(&conn, None, 2_000).unwrap().is_none());
    }

    /// A row stored by a server from before values were stored holds the rendered answer:
    /// a retry after the upgrade still gets exactly that answer.
    #[test]
    fn rows_from_before_answer_as_they_were_stored() {
        let conn = table();
        conn.execute(
            "INSERT INTO idempotency VALUES ('POST /observe', 'k1', '{}', 200,
             '{\"observations\":[7],\"n\":7}', 1000)",
            [],
        )
        .unwrap();
        match replayed::<Vec<i64>>(&conn, Some(&key("{}")), 2_000).unwrap() {
            Some(Written::Answered(answer)) => assert_eq!(
                answer,
                Answer {
                    status: 200,
                    body: "{\"observations\":[7],\"n\":7}".into()
                }
            ),
            other => panic!("{other:?}"),
        }
    }
}
