//! Request ids: every answer carries `x-request-id`, every log line of the request carries it
//! as `request_id`, and a 5xx message names it, so a user can quote the one id that finds the
//! request's log lines. A client's own id is kept when it is sane, so ids can follow a request
//! across services; otherwise the server makes one.

use std::fmt;
use std::time::Instant;

use axum::extract::Request;
use axum::http::{HeaderMap, HeaderValue};
use axum::middleware::Next;
use axum::response::Response;
use tracing::Instrument;

pub(crate) const HEADER: &str = "x-request-id";

/// Longer ids than this are not taken from clients: they would bloat every log line.
const MAX_LEN: usize = 128;

/// 1 to 128 of `A-Z a-z 0-9 - _ . : / + = @`: nothing that could break a log line or a header.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct RequestId(String);

tokio::task_local! {
    /// The id of the request this task is answering.
    static CURRENT: RequestId;
}

impl RequestId {
    pub(crate) fn parse(id: &str) -> Option<RequestId> {
        let allowed = |b: u8| b.is_ascii_alphanumeric() || b"-_.:/+=@".contains(&b);
        ((1..=MAX_LEN).contains(&id.len()) && id.bytes().all(allowed))
            .then(|| RequestId(id.to_string()))
    }

    fn from_client(headers: &HeaderMap) -> Option<RequestId> {
        RequestId::parse(headers.get(HEADER)?.to_str().ok()?)
    }

    /// 64 random bits: unique enough to find one request in any log.
    fn generate() -> RequestId {
        RequestId(format!("{:016x}", rand::random::<u64>()))
    }

    /// The id of the request being answered, if this runs inside one.
    pub(crate) fn current() -> Option<RequestId> {
        CURRENT.try_with(RequestId::clone).ok()
    }

    pub(crate) fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for RequestId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// The outermost layer: picks the id, runs the request in its span and logs the answer.
pub(crate) async fn track(request: Request, next: Next) -> Response {
    let id = RequestId::from_client(request.headers()).unwrap_or_else(RequestId::generate);
    let span = tracing::info_span!(
        "request",
        request_id = %id,
        method = %request.method(),
        path = %request.uri().path(),
    );
    let started = Instant::now();
    let mut response = CURRENT
        .scope(id.clone(), next.run(request))
        .instrument(span.clone())
        .await;
    span.in_scope(|| {
        tracing::info!(
            status = response.status().as_u16(),
            latency_ms = started.elapsed().as_secs_f64() * 1e3,
            "answered"
        );
    });
    let value = HeaderValue::from_str(id.as_str()).expect("request ids are visible ASCII");
    response.headers_mut().insert(HEADER, value);
    response
}

#[cfg(test)]
mod tests {
    use super::super::error::AppError;
    use super::*;
    use crate::error_code::ErrorCode;

    #[test]
    fn only_sane_client_ids_are_kept() {
        for good in [
            "a",
            "3f2a9c1e-0b7d-4e6f-9a8b-1c2d3e4f5a6b",
            "req:42/b64+x=@z",
            &"x".repeat(128),
        ] {
            assert_eq!(RequestId::parse(good).unwrap().as_str(), good);
        }
        for bad in ["", "a b", "a\nb", "é", "a\"b", "<x>", &"x".repeat(129)] {
            assert_eq!(RequestId::parse(bad), None, "{bad:?}");
        }
    }

    #[test]
    fn generated_ids_are_sane_and_distinct() {
        let a = RequestId::generate();
        let b = RequestId::generate();
        assert_ne!(a, b);
        assert_eq!(RequestId::parse(a.as_str()), Some(a.clone()));
        assert_eq!(a.as_str().len(), 16);
    }

    #[tokio::test]
    async fn an_internal_error_names_the_id_and_nothing_else() {
        let failure = || AppError::internal("stored spec of /srv/besd.db is unreadable");
        let outside = failure().body().error;
        assert_eq!(
            (outside.code.as_str(), outside.message.as_str()),
            ("internal", "internal error")
        );
        let id = RequestId::parse("r-7").unwrap();
        let inside = CURRENT.scope(id, async { failure().body() }).await.error;
        assert_eq!(inside.message, "internal error; request id r-7");
        // Client errors keep their message: it is what the client must fix.
        let invalid = AppError::invalid(ErrorCode::InvalidTheta, "theta[1] = 3 is outside [0, 1]");
        assert_eq!(
            invalid.body().error.message,
            "theta[1] = 3 is outside [0, 1]"
        );
    }

    #[tokio::test]
    async fn the_current_id_is_the_scope_s() {
        assert_eq!(RequestId::current(), None);
        let id = RequestId::parse("r1").unwrap();
        let seen = CURRENT
            .scope(id.clone(), async { RequestId::current() })
            .await;
        assert_eq!(seen, Some(id));
    }
}
