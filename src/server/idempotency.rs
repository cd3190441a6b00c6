//! The Idempotency-Key header: a retry with the same key and body answers the first answer
//! and changes nothing; the same key with another body, or while the first request still
//! runs, is 409. The store keeps what the effect did in the effect's own transaction and hands
//! it back; the answer is rendered here, after, from that value alone.

use crate::error_code::ErrorCode;
use std::collections::HashSet;
use std::sync::Mutex;

use axum::http::{header, HeaderMap, HeaderValue};
use axum::response::{IntoResponse, Response};
use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::Value;

use super::error::AppError;
use super::App;
use crate::store::{Answer, IdemKey, Written};

pub(crate) const HEADER: &str = "idempotency-key";

/// Keys whose first request is still running.
#[derive(Default)]
pub(crate) struct InFlight(Mutex<HashSet<(&'static str, String)>>);

/// A claimed key: released when the request ends, whatever happens to it.
pub(crate) struct Claim {
    key: IdemKey,
    inflight: App,
}

impl Drop for Claim {
    fn drop(&mut self) {
        let mut set = self
            .inflight
            .inflight
            .0
            .lock()
            .expect("in-flight set poisoned");
        set.remove(&(self.key.route, self.key.key.clone()));
    }
}

pub(crate) enum Begin {
    /// No key: nothing to deduplicate.
    None,
    /// The key was used before: the first request's answer.
    Replay(Response),
    Claimed(Claim),
}

impl Begin {
    /// The key to store the effect under.
    pub(crate) fn key(&self) -> Option<IdemKey> {
        match self {
            Begin::Claimed(claim) => Some(claim.key.clone()),
            _ => None,
        }
    }
}

fn parse_key(headers: &HeaderMap) -> Result<Option<String>, AppError> {
    let Some(value) = headers.get(HEADER) else {
        return Ok(None);
    };
    match value.to_str() {
        Ok(key) if (1..=255).contains(&key.len()) && key.bytes().all(|b| b.is_ascii_graphic()) => {
            Ok(Some(key.to_string()))
        }
        _ => Err(AppError::invalid(
            ErrorCode::InvalidIdempotencyKey,
            "Idempotency-Key must be 1 to 255 visible ASCII characters",
        )),
    }
}

/// Claims the request's key (if any), or answers what the key's first request did, rendered
/// by `render` as a fresh effect would be.
pub(crate) async fn begin<T: DeserializeOwned>(
    app: &App,
    route: &'static str,
    headers: &HeaderMap,
    body: &Value,
    render: impl FnOnce(&T) -> Answer,
) -> Result<Begin, AppError> {
    let Some(key) = parse_key(headers)? else {
        return Ok(Begin::None);
    };
    let key = IdemKey {
        route,
        key,
        request: body.to_string(),
    };
    let fresh = app
        .inflight
        .0
        .lock()
        .expect("in-flight set poisoned")
        .insert((route, key.key.clone()));
    if !fresh {
        return Err(AppError::conflict(
            ErrorCode::IdempotencyInFlight,
            format!(
                "a request with Idempotency-Key {:?} is still running",
                key.key
            ),
        ));
    }
    let claim = Claim {
        key,
        inflight: app.clone(),
    };
    match app.service.replay::<T>(&claim.key).await? {
        Some(written) => Ok(Begin::Replay(finish(written, render))),
        None => Ok(Begin::Claimed(claim)),
    }
}

/// Renders a value as the JSON answer with this status.
pub(crate) fn answer<T: Serialize>(status: u16, value: &T) -> Answer {
    Answer {
        status,
        body: serde_json::to_string(value).expect("answers serialise"),
    }
}

pub(crate) fn respond(answer: Answer) -> Response {
    let status =
        axum::http::StatusCode::from_u16(answer.status).unwrap_or(axum::http::StatusCode::OK);
    let mut response = (status, answer.body).into_response();
    response.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("application/json"),
    );
    response
}

/// The response for a store write: what it did rendered, whether now or under the key
/// before (or the answer a server from before stored).
pub(crate) fn finish<T>(written: Written<T>, render: impl FnOnce(&T) -> Answer) -> Response {
    match written {
        Written::Fresh(value) | Written::Replay(value) => respond(render(&value)),
        Written::Answered(answer) => respond(answer),
    }
}
