//! Request ids: on every answer, on every log line of the request, and named by 5xx messages,
//! whose details go only to the log.

use std::cell::RefCell;
use std::io::Write;
use std::sync::{Arc, Mutex, Once};

use reqwest::{Method, StatusCode};
use serde_json::{json, Value};

use crate::helpers::{spawn_app, spawn_with_token};

/// The log lines of this test's thread. `#[tokio::test]` runs the server's tasks on the
/// test's own thread, so these are exactly this server's request lines. One global
/// subscriber routes each line to its thread's log: thread-local subscribers would share
/// callsite caches across the tests running at once and miss lines.
#[derive(Clone, Default)]
struct Log(Arc<Mutex<Vec<u8>>>);

thread_local! {
    static THREAD_LOG: RefCell<Option<Log>> = const { RefCell::new(None) };
}

/// Writes into the emitting thread's log, if it has one.
struct ThreadLog;

impl Write for ThreadLog {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        THREAD_LOG.with(|log| {
            if let Some(log) = &*log.borrow() {
                log.0.lock().unwrap().extend_from_slice(bytes);
            }
        });
        Ok(bytes.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Log {
    fn capture() -> Log {
        static INSTALL: Once = Once::new();
        INSTALL.call_once(|| {
            let subscriber = tracing_subscriber::fmt()
                .json()
                .with_max_level(tracing::Level::INFO)
                .with_writer(|| ThreadLog)
                .finish();
            tracing::subscriber::set_global_default(subscriber).unwrap();
        });
        let log = Log::default();
        THREAD_LOG.with(|l| *l.borrow_mut() = Some(log.clone()));
        log
    }

    /// The JSON lines written since the last call.
    fn take(&self) -> Vec<Value> {
        let bytes = std::mem::take(&mut *self.0.lock().unwrap());
        String::from_utf8(bytes)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    }
}

async fn send(request: reqwest::RequestBuilder) -> (StatusCode, String, Value) {
    let response = request.send().await.expect("the server answers");
    let id = response
        .headers()
        .get("x-request-id")
        .expect("every answer has an x-request-id")
        .to_str()
        .unwrap()
        .to_string();
    let status = response.status();
    let body = response.json().await.unwrap_or(Value::Null);
    (status, id, body)
}

fn generated(id: &str) -> bool {
    id.len() == 16 && id.bytes().all(|b| b.is_ascii_hexdigit())
}

#[tokio::test]
async fn every_answer_carries_a_request_id() {
    let app = spawn_with_token("s3cret").await;
    let anonymous = reqwest::Client::new();
    let at = |path: &str| format!("{}{path}", app.base);
    let mut ids = Vec::new();
    for (request, status) in [
        (anonymous.get(at("/healthz")), StatusCode::OK),
        (anonymous.get(at("/studies")), StatusCode::UNAUTHORIZED),
        (app.request(Method::GET, "/nowhere"), StatusCode::NOT_FOUND),
        (
            app.request(Method::PUT, "/studies"),
            StatusCode::METHOD_NOT_ALLOWED,
        ),
        (
            app.request(Method::POST, "/studies")
                .json(&json!({"name": "a b"})),
            StatusCode::UNPROCESSABLE_ENTITY,
        ),
        (app.request(Method::GET, "/openapi.yaml"), StatusCode::OK),
    ] {
        let (got, id, _) = send(request).await;
        assert_eq!(got, status);
        assert!(generated(&id), "{id:?}");
        ids.push(id);
    }
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), 6, "ids are distinct");
}

#[tokio::test]
async fn a_sane_client_id_is_kept_and_any_other_replaced() {
    let app = spawn_app().await;
    let with = |id: &str| {
        app.request(Method::GET, "/healthz")
            .header("x-request-id", id)
    };
    for sane in [
        "abc-123",
        "3f2a9c1e-0b7d-4e6f-9a8b-1c2d3e4f5a6b",
        "trace:7/x+y=@z",
    ] {
        assert_eq!(send(with(sane)).await.1, sane);
    }
    for insane in ["a b", "<script>", "a\"b", &"x".repeat(129)] {
        let (_, id, _) = send(with(insane)).await;
        assert!(generated(&id), "{insane:?} gave {id:?}");
    }
}

#[tokio::test]
async fn every_log_line_of_a_request_carries_its_id() {
    let log = Log::capture();
    let app = spawn_app().await;
    app.create_study("s", json!({})).await;
    log.take();

    let (status, id, _) = send(
        app.request(Method::POST, "/observe")
            .header("x-request-id", "observe-1")
            .json(&json!({"study": "s", "theta": [0.5, 0.5], "tau": 10, "y": 1.0})),
    )
    .await;
    assert_eq!((status, id.as_str()), (StatusCode::OK, "observe-1"));
    let lines = log.take();
    assert!(!lines.is_empty());
    for line in &lines {
        assert_eq!(line["span"]["request_id"], "observe-1", "{line}");
    }
    let answered = lines.iter().find(|l| l["fields"]["message"] == "answered");
    assert_eq!(answered.unwrap()["fields"]["status"], 200);
}

#[tokio::test]
async fn a_5xx_names_its_request_id_and_only_the_log_has_the_details() {
    let log = Log::capture();
    let app = spawn_app().await;
    app.create_study("s", json!({})).await;
    app.store.writer_pragma("query_only = ON").await.unwrap();
    log.take();

    let observe = json!({"study": "s", "theta": [0.5, 0.5], "tau": 10, "y": 1.0});
    let (status, id, body) = send(
        app.request(Method::POST, "/observe")
            .header("x-request-id", "quote-me")
            .json(&observe),
    )
    .await;
    assert_eq!(
        (status, id.as_str()),
        (StatusCode::SERVICE_UNAVAILABLE, "quote-me")
    );
    assert_eq!(
        body["error"],
        json!({"code": "storage_unavailable",
               "message": "storage unavailable (the database is readonly); request id quote-me"})
    );
    let lines = log.take();
    let failed = lines
        .iter()
        .find(|l| l["fields"]["message"] == "request failed")
        .expect("the failure is logged");
    assert_eq!(failed["level"], "ERROR");
    assert_eq!(failed["span"]["request_id"], "quote-me");
    let detail = failed["fields"]["detail"].as_str().unwrap();
    assert!(detail.contains("readonly"), "{detail}");

    // A generated id is named just the same.
    let (_, id, body) = send(app.request(Method::POST, "/observe").json(&observe)).await;
    let message = body["error"]["message"].as_str().unwrap();
    assert!(
        generated(&id) && message.ends_with(&format!("; request id {id}")),
        "{message}"
    );
}

#[tokio::test]
async fn the_token_never_reaches_the_log() {
    let log = Log::capture();
    let app = spawn_with_token("s3cret-token").await;
    app.create_study("s", json!({})).await;
    let anonymous = reqwest::Client::new();
    let at = |path: &str| format!("{}{path}", app.base);
    anonymous
        .get(at("/studies"))
        .bearer_auth("s3cret-wrong")
        .send()
        .await
        .unwrap();
    anonymous
        .post(at("/login"))
        .form(&[("token", "s3cret-token"), ("next", "/")])
        .send()
        .await
        .unwrap();
    anonymous
        .post(at("/login"))
        .form(&[("token", "s3cret-wrong"), ("next", "/")])
        .send()
        .await
        .unwrap();
    app.store.writer_pragma("query_only = ON").await.unwrap();
    let (status, _) = app
        .post(
            "/observe",
            json!({"study": "s", "theta": [0.5, 0.5], "tau": 10, "y": 1.0}),
        )
        .await;
    assert_eq!(status, StatusCode::SERVICE_UNAVAILABLE);
    let lines = log.take();
    assert!(lines.len() >= 5);
    for line in &lines {
        assert!(!line.to_string().contains("s3cret"), "{line}");
    }
}
