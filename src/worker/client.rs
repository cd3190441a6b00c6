//! A small JSON client for the besd HTTP API that survives a flaky network and a restarting
//! server: connection errors, timeouts, 5xx answers and "idempotency key still in flight"
//! conflicts are retried with exponential backoff and jitter. Every retry of a request sends
//! the same `Idempotency-Key`, so the server applies a retried `/observe` or `/suggest` once.

use std::time::Duration;

use rand::Rng;
use reqwest::{Method, StatusCode};
use serde_json::Value;

/// Why a request failed for good.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// The server answered with an error that a retry would not change (4xx).
    #[error("{method} {path}: {status} {code}: {message}")]
    Api {
        method: Method,
        path: String,
        status: StatusCode,
        code: String,
        message: String,
    },
    /// Every attempt failed to reach the server or got a 5xx answer.
    #[error("{method} {path}: gave up after {attempts} attempts: {last}")]
    Unreachable {
        method: Method,
        path: String,
        attempts: u32,
        last: String,
    },
    #[error("{method} {path}: the answer is not the JSON expected: {detail}")]
    BadAnswer {
        method: Method,
        path: String,
        detail: String,
    },
    #[error("the server URL {0:?} is not an http:// URL")]
    BadUrl(String),
}

impl ClientError {
    /// The HTTP status of an API error, if that is what this is.
    pub fn status(&self) -> Option<StatusCode> {
        match self {
            ClientError::Api { status, .. } => Some(*status),
            _ => None,
        }
    }
}

/// How often and how patiently to retry.
#[derive(Debug, Clone, Copy)]
pub struct RetryPolicy {
    /// Attempts in all, the first included.
    pub attempts: u32,
    /// The delay before the first retry; it doubles at each further one...
    pub base: Duration,
    /// ... up to this.
    pub max: Duration,
}

impl Default for RetryPolicy {
    /// About two minutes of trying: long enough to ride out a server restart.
    fn default() -> Self {
        RetryPolicy {
            attempts: 12,
            base: Duration::from_millis(250),
            max: Duration::from_secs(20),
        }
    }
}

impl RetryPolicy {
    /// The pause before retry number `retry` (0-based): "equal jitter", a uniform draw in
    /// [d/2, d] with d = min(max, base · 2^retry), so concurrent workers that failed
    /// together do not come back together.
    pub fn delay<R: Rng + ?Sized>(&self, retry: u32, rng: &mut R) -> Duration {
        let d = self
            .base
            .saturating_mul(1u32 << retry.min(20))
            .min(self.max);
        let half = d / 2;
        half + half.mul_f64(rng.random::<f64>())
    }
}

/// A fresh random Idempotency-Key (128 bits, hex).
pub fn idempotency_key() -> String {
    format!("{:032x}", rand::rng().random::<u128>())
}

#[derive(Debug, Clone)]
pub struct Client {
    http: reqwest::Client,
    base: String,
    token: Option<String>,
    retry: RetryPolicy,
}

impl Client {
    /// `base` is the server's root URL, e.g. `http://127.0.0.1:8080`.
    pub fn new(
        base: &str,
        token: Option<String>,
        retry: RetryPolicy,
    ) -> Result<Client, ClientError> {
        let url = reqwest::Url::parse(base).map_err(|_| ClientError::BadUrl(base.to_string()))?;
        if url.scheme() != "http" || url.host().is_none() {
            return Err(ClientError::BadUrl(base.to_string()));
        }
        let http = reqwest::Client::builder()
            .connect_timeout(Duration::from_secs(5))
            // A suggestion waits for the study's engine lock and a model fit.
            .timeout(Duration::from_secs(300))
            .build()
            .map_err(|e| ClientError::BadUrl(format!("{base}: {e}")))?;
        Ok(Client {
            http,
            base: base.trim_end_matches('/').to_string(),
            token,
            retry,
        })
    }

    pub async fn get(&self, path: &str) -> Result<Value, ClientError> {
        self.send(Method::GET, path, None, None).await
    }

    /// A POST whose retries carry one Idempotency-Key.
    pub async fn post(&self, path: &str, body: &Value) -> Result<Value, ClientError> {
        let key = idempotency_key();
        self.send(Method::POST, path, Some(body), Some(&key)).await
    }

    /// A POST with no body (heartbeat, abandon).
    pub async fn post_empty(&self, path: &str) -> Result<Value, ClientError> {
        self.send(Method::POST, path, None, None).await
    }

    pub async fn delete(&self, path: &str) -> Result<Value, ClientError> {
        self.send(Method::DELETE, path, None, None).await
    }

    async fn send(
        &self,
        method: Method,
        path: &str,
        body: Option<&Value>,
        key: Option<&str>,
    ) -> Result<Value, ClientError> {
        let url = format!("{}{}", self.base, path);
        let mut last = String::new();
        for attempt in 0..self.retry.attempts {
            if attempt > 0 {
                let pause = self.retry.delay(attempt - 1, &mut rand::rng());
                tracing::warn!(%method, path, attempt, ?pause, error = %last, "retrying");
                tokio::time::sleep(pause).await;
            }
            let mut request = self.http.request(method.clone(), &url);
            if let Some(token) = &self.token {
                request = request.bearer_auth(token);
            }
            if let Some(key) = key {
                request = request.header("Idempotency-Key", key);
            }
            if let Some(body) = body {
                request = request.json(body);
            }
            let response = match request.send().await {
                Ok(r) => r,
                Err(e) => {
                    last = transport_error(&e);
                    continue;
                }
            };
            let status = response.status();
            let text = match response.text().await {
                Ok(t) => t,
                Err(e) => {
                    last = transport_error(&e);
                    continue;
                }
            };
            if status.is_success() {
                if text.trim().is_empty() {
                    return Ok(Value::Null);
                }
                return serde_json::from_str(&text).map_err(|e| ClientError::BadAnswer {
                    method: method.clone(),
                    path: path.to_string(),
                    detail: e.to_string(),
                });
            }
            let (code, message) = error_body(&text);
            let in_flight = status == StatusCode::CONFLICT && code == "idempotency_in_flight";
            if status.is_server_error() || in_flight {
                last = format!("{status} {code}: {message}");
                continue;
            }
            return Err(ClientError::Api {
                method,
                path: path.to_string(),
                status,
                code,
                message,
            });
        }
        Err(ClientError::Unreachable {
            method,
            path: path.to_string(),
            attempts: self.retry.attempts,
            last,
        })
    }
}

/// reqwest's Display hides the cause ("error sending request"); the chain names it.
fn transport_error(e: &reqwest::Error) -> String {
    let mut text = e.to_string();
    let mut source = std::error::Error::source(e);
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
}

/// The `{"error": {"code", "message"}}` of docs/api.md, or the raw text of anything else.
fn error_body(text: &str) -> (String, String) {
    let parsed: Option<Value> = serde_json::from_str(text).ok();
    let error = parsed.as_ref().and_then(|v| v.get("error"));
    let field = |name: &str| {
        error
            .and_then(|e| e.get(name))
            .and_then(Value::as_str)
            .map(str::to_string)
    };
    match (field("code"), field("message")) {
        (Some(code), Some(message)) => (code, message),
        _ => ("unexpected".to_string(), text.chars().take(500).collect()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Mutex};

    use axum::extract::State;
    use axum::http::HeaderMap;
    use axum::routing::post;
    use axum::{Json, Router};
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn fast() -> RetryPolicy {
        RetryPolicy {
            attempts: 4,
            base: Duration::from_millis(1),
            max: Duration::from_millis(4),
        }
    }

    #[test]
    fn delays_grow_exponentially_with_bounded_jitter() {
        let p = RetryPolicy {
            attempts: 10,
            base: Duration::from_millis(100),
            max: Duration::from_secs(1),
        };
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        for (retry, full) in [
            (0, 100),
            (1, 200),
            (2, 400),
            (3, 800),
            (4, 1000),
            (30, 1000),
        ] {
            let full = Duration::from_millis(full);
            let draws: Vec<Duration> = (0..200).map(|_| p.delay(retry, &mut rng)).collect();
            assert!(
                draws.iter().all(|d| *d >= full / 2 && *d <= full),
                "{retry}"
            );
            // Jitter: the draws spread over the interval rather than sitting at one point.
            let lo = draws.iter().min().unwrap();
            let hi = draws.iter().max().unwrap();
            assert!(*hi - *lo > full / 4, "{retry}: {lo:?}..{hi:?}");
        }
    }

    #[test]
    fn keys_are_fresh() {
        let a = idempotency_key();
        assert_eq!(a.len(), 32);
        assert_ne!(a, idempotency_key());
    }

    #[test]
    fn only_http_urls_are_accepted() {
        for bad in [
            "",
            "localhost:8080",
            "ftp://x",
            "https://example.org",
            "http://",
        ] {
            assert!(Client::new(bad, None, fast()).is_err(), "{bad}");
        }
        assert!(Client::new("http://127.0.0.1:1/", None, fast()).is_ok());
    }

    /// A server whose first `failures` answers are 503, recording the keys it saw.
    async fn flaky(failures: usize) -> (String, Arc<Mutex<Vec<Option<String>>>>) {
        let seen: Arc<Mutex<Vec<Option<String>>>> = Arc::default();
        let app = Router::new()
            .route(
                "/observe",
                post(
                    move |State(seen): State<Arc<Mutex<Vec<Option<String>>>>>,
                          headers: HeaderMap,
                          Json(body): Json<Value>| async move {
                        let key = headers
                            .get("idempotency-key")
                            .map(|v| v.to_str().unwrap().to_string());
                        let mut seen = seen.lock().unwrap();
                        seen.push(key);
                        if seen.len() <= failures {
                            (
                                StatusCode::SERVICE_UNAVAILABLE,
                                Json(serde_json::json!({"error": {"code": "storage", "message": "busy"}})),
                            )
                        } else if body["y"] == 0 {
                            (
                                StatusCode::UNPROCESSABLE_ENTITY,
                                Json(serde_json::json!({"error": {"code": "invalid", "message": "no"}})),
                            )
                        } else {
                            (StatusCode::OK, Json(serde_json::json!({"n": seen.len()})))
                        }
                    },
                ),
            )
            .with_state(seen.clone());
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        tokio::spawn(async move { axum::serve(listener, app).await.unwrap() });
        (format!("http://{addr}"), seen)
    }

    #[tokio::test]
    async fn retries_5xx_with_the_same_key() {
        let (url, seen) = flaky(2).await;
        let client = Client::new(&url, None, fast()).unwrap();
        let answer = client
            .post("/observe", &serde_json::json!({"y": 1}))
            .await
            .unwrap();
        assert_eq!(answer["n"], 3);
        let seen = seen.lock().unwrap();
        assert_eq!(seen.len(), 3);
        assert!(seen[0].is_some());
        assert!(seen.iter().all(|k| *k == seen[0]), "{seen:?}");
    }

    #[tokio::test]
    async fn gives_up_after_the_last_attempt_and_never_retries_4xx() {
        let (url, seen) = flaky(10).await;
        let client = Client::new(&url, None, fast()).unwrap();
        let err = client
            .post("/observe", &serde_json::json!({"y": 1}))
            .await
            .unwrap_err();
        assert!(
            matches!(err, ClientError::Unreachable { attempts: 4, .. }),
            "{err}"
        );
        assert_eq!(seen.lock().unwrap().len(), 4);

        let (url, seen) = flaky(0).await;
        let client = Client::new(&url, None, fast()).unwrap();
        let err = client
            .post("/observe", &serde_json::json!({"y": 0}))
            .await
            .unwrap_err();
        assert_eq!(err.status(), Some(StatusCode::UNPROCESSABLE_ENTITY));
        assert!(err.to_string().contains("invalid: no"), "{err}");
        assert_eq!(seen.lock().unwrap().len(), 1);
    }

    #[tokio::test]
    async fn connection_refused_is_retried_then_reported() {
        // Bind then drop a listener: nothing answers on that port any more.
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let client = Client::new(&format!("http://127.0.0.1:{port}"), None, fast()).unwrap();
        let err = client.get("/healthz").await.unwrap_err();
        match err {
            ClientError::Unreachable { attempts, last, .. } => {
                assert_eq!(attempts, 4);
                assert!(!last.is_empty());
            }
            e => panic!("{e}"),
        }
    }
}
