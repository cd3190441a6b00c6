use std::path::PathBuf;
use std::sync::Arc;

use besd::server::{self, App, Options};
use besd::service::Service;
use besd::store::Store;
use besd::trial::ManualClock;
use reqwest::{Method, StatusCode};
use serde_json::{json, Value};
use tempfile::TempDir;
use tokio::sync::oneshot;
use tokio::task::JoinHandle;

pub struct TestApp {
    pub base: String,
    pub store: Store,
    pub client: reqwest::Client,
    pub dir: Arc<TempDir>,
    pub token: Option<String>,
    stop: Option<oneshot::Sender<()>>,
    task: Option<JoinHandle<std::io::Result<()>>>,
}

pub async fn spawn_app() -> TestApp {
    spawn_in(Arc::new(TempDir::new().unwrap()), None).await
}

pub async fn spawn_with_token(token: &str) -> TestApp {
    spawn_in(Arc::new(TempDir::new().unwrap()), Some(token.to_string())).await
}

/// A server on the database file of `dir` (so a restart can reuse it).
pub async fn spawn_in(dir: Arc<TempDir>, token: Option<String>) -> TestApp {
    let store = Store::open(&db_path(&dir)).await.expect("database opens");
    spawn(dir, store, token).await
}

pub async fn spawn_on_store(dir: Arc<TempDir>, store: Store) -> TestApp {
    spawn(dir, store, None).await
}

/// A server whose time stands still until the test advances `clock`.
pub async fn spawn_with_clock(clock: Arc<ManualClock>) -> TestApp {
    let dir = Arc::new(TempDir::new().unwrap());
    let store = Store::open(&db_path(&dir)).await.expect("database opens");
    serve(dir, Service::with_clock(store, clock), None).await
}

/// A server set up with `options` (tokens, backup directory); the helper's client sends no
/// token.
pub async fn spawn_with_options(options: Options) -> TestApp {
    let dir = Arc::new(TempDir::new().unwrap());
    let store = Store::open(&db_path(&dir)).await.expect("database opens");
    let app = App::with_options(Arc::new(Service::new(store)), options);
    serve_app(dir, app, None).await
}

async fn spawn(dir: Arc<TempDir>, store: Store, token: Option<String>) -> TestApp {
    serve(dir, Service::new(store), token).await
}

async fn serve(dir: Arc<TempDir>, service: Service, token: Option<String>) -> TestApp {
    let app = App::with_service(Arc::new(service), token.as_deref());
    serve_app(dir, app, token).await
}

async fn serve_app(dir: Arc<TempDir>, app: App, token: Option<String>) -> TestApp {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let base = format!("http://{}", listener.local_addr().unwrap());
    // The service's own handle, so that the test's store reads the service's clock.
    let store = app.service().store().clone();
    let (stop, stopped) = oneshot::channel::<()>();
    let task = tokio::spawn(server::run(listener, app, async {
        let _ = stopped.await;
    }));
    TestApp {
        base,
        store,
        client: reqwest::Client::new(),
        dir,
        token,
        stop: Some(stop),
        task: Some(task),
    }
}

pub fn db_path(dir: &TempDir) -> PathBuf {
    dir.path().join("besd.db")
}

impl TestApp {
    /// Graceful shutdown: running requests finish and queued writes are committed.
    pub async fn stop(mut self) -> Arc<TempDir> {
        let _ = self.stop.take().unwrap().send(());
        self.task.take().unwrap().await.unwrap().unwrap();
        self.dir.clone()
    }

    pub fn request(&self, method: Method, path: &str) -> reqwest::RequestBuilder {
        let r = self.client.request(method, format!("{}{path}", self.base));
        match &self.token {
            Some(t) => r.bearer_auth(t),
            None => r,
        }
    }

    pub async fn send(&self, r: reqwest::RequestBuilder) -> (StatusCode, Value) {
        let response = r.send().await.expect("the server answers");
        let status = response.status();
        let text = response.text().await.unwrap();
        let body = if text.is_empty() {
            Value::Null
        } else {
            serde_json::from_str(&text).unwrap_or(Value::String(text))
        };
        (status, body)
    }

    pub async fn post(&self, path: &str, body: Value) -> (StatusCode, Value) {
        self.send(self.request(Method::POST, path).json(&body))
            .await
    }

    /// The body of a GET as text (YAML, Prometheus, CSV).
    pub async fn get_text(&self, path: &str) -> String {
        let response = self.request(Method::GET, path).send().await.unwrap();
        response.text().await.unwrap()
    }

    pub async fn get(&self, path: &str) -> (StatusCode, Value) {
        self.send(self.request(Method::GET, path)).await
    }

    /// A 2-d study with budgets 10, 30, 100.
    pub async fn create_study(&self, name: &str, extra: Value) -> Value {
        let mut spec = json!({
            "name": name,
            "space": [{"name": "x", "low": 0.0, "high": 1.0}, {"name": "y", "low": -2.0, "high": 2.0}],
            "budgets": [10, 30, 100],
            "goal": "minimize",
            "initial_design": 3,
        });
        for (k, v) in extra.as_object().unwrap() {
            spec[k] = v.clone();
        }
        let (status, body) = self.post("/studies", spec).await;
        assert_eq!(status, StatusCode::CREATED, "{body}");
        body
    }

    pub async fn suggest(&self, body: Value) -> Vec<Value> {
        let (status, answer) = self.post("/suggest", body).await;
        assert_eq!(status, StatusCode::OK, "{answer}");
        answer["trials"].as_array().unwrap().clone()
    }

    pub async fn observe(&self, body: Value) -> Value {
        let (status, answer) = self.post("/observe", body).await;
        assert_eq!(status, StatusCode::OK, "{answer}");
        answer
    }
}

/// A smooth test score: lowest near x = 0.3, y = 0.5, better with more budget.
pub fn score(theta: &[f64], tau: u64) -> f64 {
    (theta[0] - 0.3).powi(2) + 0.25 * (theta[1] - 0.5).powi(2) + 5.0 / tau as f64
}

pub fn theta_of(trial: &Value) -> Vec<f64> {
    trial["theta"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

/// Asserts an error answer: its status and code.
#[track_caller]
pub fn assert_error(answer: &(StatusCode, Value), status: StatusCode, code: &str) {
    assert_eq!(answer.0, status, "{}", answer.1);
    assert_eq!(answer.1["error"]["code"], code, "{}", answer.1);
    assert!(
        answer.1["error"]["message"]
            .as_str()
            .is_some_and(|m| !m.is_empty()),
        "{}",
        answer.1
    );
}
