use std::collections::HashSet;
use std::sync::Arc;
use std::time::Instant;

use reqwest::StatusCode;
use serde_json::{json, Value};
use tokio::sync::Mutex;

use crate::helpers::{score, spawn_app, theta_of, TestApp};

const WORKERS: usize = 32;
const ROUNDS: usize = 3;
const IMPORTERS: usize = 8;
const IMPORTS: usize = 40;

/// Every answer of the test: no 5xx, never a locked database.
#[track_caller]
fn healthy(path: &str, answer: &(StatusCode, Value)) {
    let text = answer.1.to_string();
    assert!(
        !answer.0.is_server_error() && !text.contains("locked"),
        "{path}: {} {text}",
        answer.0
    );
}

/// (θ, τ) of the pending trials, asserting that no two are alike.
async fn pending_distinct(app: &TestApp, study: &str) -> usize {
    let answer = app
        .get(&format!("/studies/{study}/trials?state=pending"))
        .await;
    healthy("trials", &answer);
    let pending = answer.1["trials"].as_array().unwrap();
    let keys: HashSet<String> = pending
        .iter()
        .map(|t| format!("{}@{}", t["theta"], t["tau"]))
        .collect();
    assert_eq!(
        keys.len(),
        pending.len(),
        "two pending trials alike: {pending:?}"
    );
    pending.len()
}

/// 32 workers run the suggest/observe loop on one study while importers post to another:
/// every request answers, no two pending trials are ever alike, and no trial goes missing.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn many_workers_and_importers_at_once() {
    let app = Arc::new(spawn_app().await);
    app.create_study("loop", json!({"initial_design": 48}))
        .await;
    app.create_study("imports", json!({})).await;
    let handed = Arc::new(Mutex::new(Vec::new()));

    let mut tasks = Vec::new();
    for w in 0..WORKERS {
        let (app, handed) = (app.clone(), handed.clone());
        tasks.push(tokio::spawn(async move {
            for _ in 0..ROUNDS {
                let worker = format!("w{w}");
                let answer = app
                    .post("/suggest", json!({"study": "loop", "worker": worker}))
                    .await;
                healthy("suggest", &answer);
                assert_eq!(answer.0, StatusCode::OK, "{}", answer.1);
                let trial = answer.1["trials"][0].clone();
                handed.lock().await.push(trial["trial"].as_i64().unwrap());
                pending_distinct(&app, "loop").await;
                let y = score(&theta_of(&trial), trial["tau"].as_u64().unwrap());
                let answer = app
                    .post(
                        "/observe",
                        json!({"study": "loop", "trial": trial["trial"], "y": y}),
                    )
                    .await;
                healthy("observe", &answer);
                assert_eq!(answer.0, StatusCode::OK, "{}", answer.1);
            }
        }));
    }
    for i in 0..IMPORTERS {
        let app = app.clone();
        tasks.push(tokio::spawn(async move {
            for j in 0..IMPORTS {
                let theta = [(i as f64 + 0.5) / IMPORTERS as f64, j as f64 / IMPORTS as f64];
                let answer = app
                    .post(
                        "/observe",
                        json!({"study": "imports", "theta": theta, "tau": 30, "y": score(&theta, 30)}),
                    )
                    .await;
                healthy("import", &answer);
                assert_eq!(answer.0, StatusCode::OK, "{}", answer.1);
            }
        }));
    }
    for task in tasks {
        task.await.unwrap();
    }

    // Every handed-out trial is a distinct trial, complete, with its observation stored.
    let handed = handed.lock().await.clone();
    assert_eq!(
        handed.iter().collect::<HashSet<_>>().len(),
        WORKERS * ROUNDS
    );
    let (_, listed) = app.get("/studies/loop/trials").await;
    let listed = listed["trials"].as_array().unwrap();
    assert_eq!(listed.len(), WORKERS * ROUNDS);
    assert!(
        listed.iter().all(|t| t["state"] == "complete"),
        "{listed:?}"
    );
    let (_, study) = app.get("/studies/loop").await;
    assert_eq!(study["n_observations"], WORKERS * ROUNDS);
    let (_, study) = app.get("/studies/imports").await;
    assert_eq!(study["n_observations"], IMPORTERS * IMPORTS);
}

/// A suggest that fits a model on 200 observations takes a while; observes to the same study
/// and to another one complete meanwhile. Measured by when each finished relative to the
/// suggest, not by how fast.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn observes_complete_while_a_heavy_suggest_runs() {
    let app = Arc::new(spawn_app().await);
    app.create_study("heavy", json!({"initial_design": 5}))
        .await;
    app.create_study("light", json!({})).await;
    for i in 0..200 {
        let theta = [(i % 20) as f64 / 19.0, -2.0 + 4.0 * (i / 20) as f64 / 9.0];
        let tau = [10, 30, 100][i % 3];
        app.observe(json!({"study": "heavy", "theta": theta, "tau": tau, "y": score(&theta, tau)}))
            .await;
    }

    let started = Instant::now();
    let heavy = {
        let app = app.clone();
        tokio::spawn(async move {
            let answer = app.post("/suggest", json!({"study": "heavy"})).await;
            (answer, started.elapsed())
        })
    };
    let mut finished = Vec::new();
    while !heavy.is_finished() {
        for study in ["heavy", "light"] {
            let answer = app
                .post(
                    "/observe",
                    json!({"study": study, "theta": [0.5, 0.5], "tau": 10, "y": 1.0}),
                )
                .await;
            healthy("observe", &answer);
            assert_eq!(answer.0, StatusCode::OK, "{}", answer.1);
            finished.push(started.elapsed());
        }
    }
    let (answer, suggest_took) = heavy.await.unwrap();
    healthy("suggest", &answer);
    assert_eq!(answer.0, StatusCode::OK, "{}", answer.1);
    assert_eq!(answer.1["trials"][0]["phase"], "model");
    let during = finished.iter().filter(|t| **t < suggest_took).count();
    println!(
        "heavy suggest (n = 200) took {suggest_took:?}; {during} of {} observes finished before it",
        finished.len()
    );
    assert!(
        during >= 4,
        "observes waited for the suggest: {finished:?} vs {suggest_took:?}"
    );
}
