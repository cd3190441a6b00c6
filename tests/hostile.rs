//! Hostile input: arbitrary methods, paths, queries, headers and bodies sent straight into the
//! router (tower `oneshot`, no sockets). Whatever arrives, the answer is never a 5xx nor a
//! panic, an error always has the JSON error shape, and a rejected request leaves the history
//! (studies, trials, observations, stored idempotency answers) exactly as it was.

use std::sync::atomic::{AtomicUsize, Ordering};

use axum::body::Body;
use axum::http::{Request, StatusCode};
use axum::Router;
use besd::server::{self, App};
use besd::store::Store;
use http_body_util::BodyExt;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use serde_json::{json, Value};
use sqlx::SqlitePool;
use tempfile::TempDir;
use tower::ServiceExt;

/// A request as generated; Debug shows what broke the server when a case fails.
#[derive(Debug, Clone)]
struct Hostile {
    method: &'static str,
    path: String,
    content_type: Option<String>,
    idempotency_key: Option<String>,
    authorization: Option<String>,
    body: Vec<u8>,
}

/// Numbers and strings that tend to break validation: spelled-out NaN and Infinity are
/// handled in `raw_number`, these are the representable extremes.
fn hostile_value() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(json!(null)),
        Just(json!(true)),
        Just(json!(0)),
        Just(json!(-1)),
        Just(json!(i64::MIN)),
        Just(json!(i64::MAX)),
        Just(json!(u64::MAX)),
        Just(json!(1e308)),
        Just(json!(-1e308)),
        Just(json!(5e-324)),
        Just(json!(1e12)),
        Just(json!(1.000_000_1e12)),
        Just(json!(0.5)),
        Just(json!(10)),
        Just(json!(100)),
        Just(json!(101)),
        Just(json!("")),
        Just(json!("s")),
        Just(json!("NaN")),
        Just(json!("../..")),
        Just(json!("é名🦀\u{0}\u{202e}")),
        any::<f64>()
            .prop_filter("JSON numbers are finite", |x| x.is_finite())
            .prop_map(|x| json!(x)),
        any::<i64>().prop_map(|x| json!(x)),
        "\\PC{0,80}".prop_map(Value::String),
    ];
    leaf.prop_recursive(3, 24, 6, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..6).prop_map(Value::Array),
            prop::collection::btree_map("[a-z_]{1,10}", inner, 0..5)
                .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

/// A plausible request body with some fields replaced, added or removed: deep enough to reach
/// the validation behind the JSON parser.
fn near_valid_body() -> impl Strategy<Value = Value> {
    let templates = vec![
        json!({"study": "s", "theta": [0.5, 0.5], "tau": 10, "y": 1.0}),
        json!({"study": "s", "theta": [0.5, 0.5], "tau": 10, "y": 1.0, "y_var": 0.1}),
        json!({"study": "s", "trial": 1, "y": 1.0}),
        json!({"study": "s", "trial": 1, "results": [{"tau": 10, "y": 1.0}, {"tau": 30, "y": 0.5}]}),
        json!({"study": "s", "worker": "w", "count": 2}),
        json!({"study": "s", "theta": [0.1, 0.1], "tau": 30}),
        json!({"study": "s", "points": [{"theta": [0.5, 0.5], "tau": 100}]}),
        json!({"study": "s", "points": [{"theta": [0.5, 0.5], "tau": 100}], "discretization": [[0.1, 0.2]]}),
        json!({"reason": "out of memory"}),
        json!({"name": "t", "space": [{"name": "x", "low": 0.0, "high": 1.0}], "budgets": [1, 2],
               "goal": "maximize", "initial_design": 2, "seed": 1, "lease_seconds": 10}),
        // The mixed study "m": θ as values and as params, in every request that takes θ.
        json!({"study": "m", "theta": ["Co", 3, 0.01], "tau": 10, "y": 1.0}),
        json!({"study": "m", "params": {"metal": "Ni", "n": 2, "p": 0.5}, "tau": 10, "y": 1.0}),
        json!({"study": "m", "theta": ["Fe", 1, 0.001], "tau": 30}),
        json!({"study": "m", "params": {"metal": "Fe", "n": 4, "p": 1.0}, "tau": 30}),
        json!({"study": "m", "points": [{"params": {"metal": "Co", "n": 1, "p": 0.1}, "tau": 100}],
               "discretization": [["Ni", 2, 0.2], {"metal": "Fe", "n": 3, "p": 0.3}]}),
    ];
    let keys = [
        "study",
        "theta",
        "tau",
        "y",
        "y_var",
        "trial",
        "results",
        "count",
        "worker",
        "points",
        "name",
        "space",
        "budgets",
        "costs",
        "goal",
        "seed",
        "lease_seconds",
        "initial_design",
        "discretization",
        "reason",
        "y_variance",
        "params",
    ];
    (
        prop::sample::select(templates),
        prop::collection::vec(
            (prop::sample::select(keys.to_vec()), hostile_value(), 0..3u8),
            0..4,
        ),
    )
        .prop_map(|(mut body, edits)| {
            let object = body.as_object_mut().unwrap();
            for (key, value, action) in edits {
                match action {
                    0 => {
                        object.remove(key);
                    }
                    _ => {
                        object.insert(key.to_string(), value);
                    }
                }
            }
            body
        })
}

/// A study creation whose parameters carry hostile types, scales, bounds and choices.
fn hostile_space_body() -> impl Strategy<Value = Value> {
    let field = prop::sample::select(vec!["type", "scale", "low", "high", "choices", "name"]);
    let typed = prop_oneof![
        Just(json!("float")),
        Just(json!("int")),
        Just(json!("categorical")),
        Just(json!("log")),
        Just(json!("linear")),
        Just(json!(["a", "a"])),
        Just(json!(["a", ""])),
        Just(json!([])),
        Just(json!(vec!["c"; 65])),
        hostile_value(),
    ];
    prop::collection::vec(
        prop::collection::vec((field, typed, any::<bool>()), 0..4),
        1..4,
    )
    .prop_map(|params| {
        let space: Vec<Value> = params
            .into_iter()
            .enumerate()
            .map(|(i, edits)| {
                let mut p = json!({"name": format!("p{i}"), "type": "int", "low": 1, "high": 8,
                                   "scale": "log"});
                let object = p.as_object_mut().unwrap();
                for (key, value, insert) in edits {
                    if insert {
                        object.insert(key.to_string(), value);
                    } else {
                        object.remove(key);
                    }
                }
                p
            })
            .collect();
        json!({"name": "h", "space": space, "budgets": [1, 2], "goal": "minimize"})
    })
}

/// Bodies no JSON serialiser would write.
fn raw_body() -> impl Strategy<Value = Vec<u8>> {
    let spelled = prop::sample::select(vec![
        "NaN",
        "-NaN",
        "Infinity",
        "-Infinity",
        "inf",
        "1e999",
        "-1e999",
        "0x10",
        "1_000",
        "99999999999999999999999999999",
        "-0",
        "01",
        ".5",
        "1.",
        "+1",
    ]);
    prop_oneof![
        // A spelled-out number where y, tau, trial, count or y_var belongs.
        (spelled.clone(), 0..5u8).prop_map(|(n, field)| {
            match field {
                0 => format!(r#"{{"study": "s", "theta": [0.5, 0.5], "tau": 10, "y": {n}}}"#),
                1 => format!(r#"{{"study": "s", "theta": [0.5, 0.5], "tau": {n}, "y": 1}}"#),
                2 => format!(r#"{{"study": "s", "trial": {n}, "y": 1}}"#),
                3 => format!(r#"{{"study": "s", "count": {n}}}"#),
                _ => format!(
                    r#"{{"study": "s", "theta": [0.5, 0.5], "tau": 10, "y": 1, "y_var": {n}}}"#
                ),
            }
            .into_bytes()
        }),
        spelled.prop_map(|number| format!(
            r#"{{"study": "s", "theta": [{number}, 0.5], "tau": 10, "y": 1}}"#
        )
        .into_bytes()),
        // Deep nesting, of arrays or objects, inside a field or as the whole body.
        (1usize..20_000, any::<bool>()).prop_map(|(depth, objects)| {
            let (open, close) = if objects {
                (r#"{"a":"#.repeat(depth), "}".repeat(depth))
            } else {
                ("[".repeat(depth), "]".repeat(depth))
            };
            format!(r#"{{"study": "s", "theta": {open}0{close}, "tau": 10, "y": 1}}"#).into_bytes()
        }),
        // Huge arrays: θ far too long, some over the 1 MiB limit.
        (1usize..300_000).prop_map(|len| {
            let theta = vec!["0.5"; len].join(",");
            format!(r#"{{"study": "s", "theta": [{theta}], "tau": 10, "y": 1}}"#).into_bytes()
        }),
        // Many trials at once.
        (1usize..5_000).prop_map(|len| {
            let results = vec![r#"{"tau": 10, "y": 1}"#; len].join(",");
            format!(r#"{{"study": "s", "trial": 1, "results": [{results}]}}"#).into_bytes()
        }),
        // Arbitrary bytes, invalid UTF-8 included.
        prop::collection::vec(any::<u8>(), 0..200),
        "\\PC{0,200}".prop_map(String::into_bytes),
    ]
}

fn path() -> impl Strategy<Value = String> {
    let name = prop_oneof![
        Just("s".to_string()),
        Just("t".to_string()),
        Just("m".to_string()),
        Just("nope".to_string()),
        Just("..".to_string()),
        Just("%2e%2e".to_string()),
        Just("%00".to_string()),
        Just("%F0%9F%A6%80%C3%A9".to_string()),
        Just("a".repeat(65)),
        Just("%ff%fe".to_string()),
        "[A-Za-z0-9._~-]{0,70}",
    ];
    let id = prop_oneof![
        Just("1".to_string()),
        Just("2".to_string()),
        Just("0".to_string()),
        Just("-1".to_string()),
        Just("99999999999999999999999".to_string()),
        Just("NaN".to_string()),
        Just("1e3".to_string()),
        Just("%20".to_string()),
        any::<i64>().prop_map(|i| i.to_string()),
    ];
    let query = prop_oneof![
        Just(String::new()),
        Just("?state=pending".to_string()),
        Just("?state=nonsense".to_string()),
        Just("?after=-1&limit=0".to_string()),
        Just("?after=NaN&limit=1e9".to_string()),
        Just("?limit=99999999999999999999".to_string()),
        Just("?format=csv".to_string()),
        Just("?format=xml".to_string()),
        Just("?study=s".to_string()),
        Just("?study=%F0%9F%A6%80".to_string()),
        Just("?study=s&study=t".to_string()),
        Just("?%zz=%".to_string()),
        "\\?[a-z=&%0-9]{0,30}",
    ];
    let route = prop_oneof![
        Just("/studies".to_string()),
        name.clone().prop_map(|n| format!("/studies/{n}")),
        name.clone().prop_map(|n| format!("/studies/{n}/trials")),
        name.clone()
            .prop_map(|n| format!("/studies/{n}/observations")),
        name.prop_map(|n| format!("/studies/{n}/model")),
        Just("/suggest".to_string()),
        Just("/observe".to_string()),
        Just("/trials".to_string()),
        id.clone().prop_map(|i| format!("/trials/{i}/heartbeat")),
        id.clone().prop_map(|i| format!("/trials/{i}/abandon")),
        id.prop_map(|i| format!("/trials/{i}/fail")),
        Just("/recommendation".to_string()),
        Just("/predict".to_string()),
        Just("/acquisition".to_string()),
        Just("/healthz".to_string()),
        Just("/metrics".to_string()),
        Just("//studies//s/".to_string()),
        "/[a-z/%0-9.]{0,40}",
    ];
    (route, query).prop_map(|(r, q)| r + &q)
}

/// The method the route answers (so most requests get past routing); `other` where a
/// route answers several.
fn natural_method(path: &str, other: &'static str) -> &'static str {
    let route = path.split('?').next().unwrap_or("");
    let posts = [
        "/suggest",
        "/observe",
        "/trials",
        "/predict",
        "/acquisition",
    ];
    if posts.iter().any(|p| route.starts_with(p)) {
        "POST"
    } else if route == "/studies"
        || (route.starts_with("/studies/") && route.matches('/').count() == 2)
    {
        other
    } else {
        "GET"
    }
}

fn hostile() -> impl Strategy<Value = Hostile> {
    let method = prop::sample::select(vec![
        "GET", "POST", "POST", "POST", "PUT", "DELETE", "PATCH", "HEAD", "OPTIONS",
    ]);
    let content_type = prop_oneof![
        3 => Just(Some("application/json".to_string())),
        1 => Just(Some("application/json; charset=utf-8".to_string())),
        1 => Just(Some("text/plain".to_string())),
        1 => Just(Some("application/x-www-form-urlencoded".to_string())),
        1 => Just(Some("application/problem+json".to_string())),
        1 => Just(Some("multipart/form-data; boundary=x".to_string())),
        1 => Just(None),
        1 => "[ -~]{0,30}".prop_map(Some),
    ];
    let idempotency_key = prop_oneof![
        3 => Just(None),
        1 => Just(Some("k".to_string())),
        1 => Just(Some(String::new())),
        1 => Just(Some("k".repeat(10_000))),
        1 => "[ -~]{1,40}".prop_map(Some),
    ];
    let authorization = prop_oneof![
        4 => Just(None),
        1 => Just(Some("Bearer".to_string())),
        1 => Just(Some("Bearer x".to_string())),
        1 => "[ -~]{0,40}".prop_map(Some),
    ];
    let body = prop_oneof![
        3 => near_valid_body().prop_map(|v| serde_json::to_vec(&v).unwrap()),
        1 => hostile_space_body().prop_map(|v| serde_json::to_vec(&v).unwrap()),
        2 => raw_body(),
        1 => hostile_value().prop_map(|v| serde_json::to_vec(&v).unwrap()),
        1 => Just(Vec::new()),
    ];
    (
        (prop::bool::weighted(0.8), method),
        path(),
        content_type,
        idempotency_key,
        authorization,
        body,
    )
        .prop_map(
            |((natural, method), path, content_type, idempotency_key, authorization, body)| {
                Hostile {
                    method: if natural {
                        natural_method(&path, method)
                    } else {
                        method
                    },
                    path,
                    content_type,
                    idempotency_key,
                    authorization,
                    body,
                }
            },
        )
}

/// Rows of everything a request could change, counted on a separate connection.
async fn history(conn: &SqlitePool) -> (i64, i64, i64, i64) {
    sqlx::query_as(
        "SELECT (SELECT COUNT(*) FROM studies), (SELECT COUNT(*) FROM trials),
                (SELECT COUNT(*) FROM observations), (SELECT COUNT(*) FROM idempotency)",
    )
    .fetch_one(conn)
    .await
    .unwrap()
}

async fn call(router: &Router, method: &str, uri: &str, body: Value) -> (StatusCode, Value) {
    let request = Request::builder()
        .method(method)
        .uri(uri)
        .header("content-type", "application/json")
        .body(Body::from(serde_json::to_vec(&body).unwrap()))
        .unwrap();
    let response = router.clone().oneshot(request).await.unwrap();
    let status = response.status();
    let bytes = response.into_body().collect().await.unwrap().to_bytes();
    (
        status,
        serde_json::from_slice(&bytes).unwrap_or(Value::Null),
    )
}

/// Study "s" with a model (five imports) and a pending trial; study "t" empty; study "m" of
/// mixed parameter types with a model and a pending trial.
async fn fixtures(router: &Router) {
    let mixed = json!({
        "name": "m",
        "space": [{"name": "metal", "type": "categorical", "choices": ["Fe", "Co", "Ni"]},
                  {"name": "n", "type": "int", "low": 1, "high": 4},
                  {"name": "p", "low": 0.001, "high": 1.0, "scale": "log"}],
        "budgets": [10, 30, 100],
        "goal": "minimize",
        "initial_design": 3,
    });
    let (status, answer) = call(router, "POST", "/studies", mixed).await;
    assert!(status.is_success(), "{answer}");
    if status == StatusCode::CREATED {
        for (i, metal) in ["Fe", "Co", "Ni", "Co", "Fe"].iter().enumerate() {
            let theta = json!([metal, 1 + i % 4, 0.001 * 5f64.powi(i as i32)]);
            let body = json!({"study": "m", "theta": theta, "tau": 10, "y": i as f64});
            let (status, answer) = call(router, "POST", "/observe", body).await;
            assert_eq!(status, StatusCode::OK, "{answer}");
        }
        let (status, answer) = call(router, "POST", "/suggest", json!({"study": "m"})).await;
        assert_eq!(status, StatusCode::OK, "{answer}");
    }
    let study = json!({
        "name": "s",
        "space": [{"name": "x", "low": 0.0, "high": 1.0}, {"name": "y", "low": 0.0, "high": 1.0}],
        "budgets": [10, 30, 100],
        "goal": "minimize",
        "initial_design": 3,
    });
    let mut other = study.clone();
    other["name"] = json!("t");
    call(router, "POST", "/studies", other).await;
    let (status, _) = call(router, "POST", "/studies", study).await;
    if status == StatusCode::OK {
        return; // already there
    }
    assert_eq!(status, StatusCode::CREATED);
    let budgets = [10, 30, 100];
    for i in 0..5 {
        let x = 0.1 + 0.2 * i as f64;
        let (status, answer) = call(
            router,
            "POST",
            "/observe",
            json!({"study": "s", "theta": [x, 1.0 - x], "tau": budgets[i % 3], "y": x * x}),
        )
        .await;
        assert_eq!(status, StatusCode::OK, "{answer}");
    }
    let (status, answer) = call(router, "POST", "/suggest", json!({"study": "s"})).await;
    assert_eq!(status, StatusCode::OK, "{answer}");
}

#[test]
fn no_request_breaks_the_server_or_the_history() {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let dir = TempDir::new().unwrap();
    let db = dir.path().join("besd.db");
    let (router, counter) = runtime.block_on(async {
        let store = Store::open(&db).await.unwrap();
        let router = server::router(App::new(store, None));
        fixtures(&router).await;
        let counter = SqlitePool::connect(&format!("sqlite://{}?mode=ro", db.display()))
            .await
            .unwrap();
        (router, counter)
    });

    let statuses = std::sync::Mutex::new(std::collections::BTreeMap::<u16, usize>::new());
    let tried = AtomicUsize::new(0);
    let rejected = AtomicUsize::new(0);
    let mut runner = TestRunner::new(Config {
        cases: 3000,
        failure_persistence: None,
        ..Config::default()
    });
    let result = runner.run(&hostile(), |case| {
        runtime.block_on(async {
            let before = history(&counter).await;
            let mut request = Request::builder().method(case.method).uri(&case.path);
            if let Some(ct) = &case.content_type {
                request = request.header("content-type", ct);
            }
            if let Some(key) = &case.idempotency_key {
                request = request.header("idempotency-key", key);
            }
            if let Some(auth) = &case.authorization {
                request = request.header("authorization", auth);
            }
            // Some generated paths or headers are not even valid HTTP: hyper would refuse
            // them before the router, so there is nothing to send.
            let Ok(request) = request.body(Body::from(case.body.clone())) else {
                return Ok(());
            };
            tried.fetch_add(1, Ordering::Relaxed);
            let response = router.clone().oneshot(request).await.unwrap();
            let status = response.status();
            *statuses.lock().unwrap().entry(status.as_u16()).or_default() += 1;
            let bytes = response.into_body().collect().await.unwrap().to_bytes();
            prop_assert!(
                !status.is_server_error(),
                "{status}: {}",
                String::from_utf8_lossy(&bytes)
            );
            if status.is_client_error() {
                rejected.fetch_add(1, Ordering::Relaxed);
                prop_assert_eq!(history(&counter).await, before, "{}", status);
            }
            // HEAD answers carry no body to check.
            if status.is_client_error() && case.method != "HEAD" {
                let error: Value = serde_json::from_slice(&bytes).map_err(|e| {
                    TestCaseError::fail(format!("{status} is not JSON ({e}): {bytes:?}"))
                })?;
                let code = error["error"]["code"].as_str().unwrap_or("");
                let message = error["error"]["message"].as_str().unwrap_or("");
                prop_assert!(
                    !code.is_empty() && code.chars().all(|c| c.is_ascii_lowercase() || c == '_'),
                    "{status}: {error}"
                );
                prop_assert!(!message.is_empty(), "{status}: {error}");
            }
            if case.method == "DELETE" && status == StatusCode::NO_CONTENT {
                fixtures(&router).await; // keep the targets alive for later cases
            }
            Ok(())
        })
    });
    let (tried, rejected) = (tried.into_inner(), rejected.into_inner());
    println!(
        "hostile requests: {tried} tried, {rejected} rejected with a 4xx; by status {:?}",
        statuses.into_inner().unwrap()
    );
    if let Err(error) = result {
        panic!("{error}");
    }
    assert!(
        rejected * 2 > tried,
        "most hostile requests should be refused"
    );
}
