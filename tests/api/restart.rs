use std::sync::Arc;

use serde_json::{json, Value};
use tempfile::TempDir;

use crate::helpers::{db_path, score, spawn_app, spawn_in, theta_of, TestApp};

async fn run_trials(app: &TestApp, rounds: usize) {
    for _ in 0..rounds {
        let t = app
            .suggest(json!({"study": "r", "worker": "w"}))
            .await
            .remove(0);
        let theta = theta_of(&t);
        let results: Vec<_> = [10, 30, 100]
            .iter()
            .filter(|&&tau| tau <= t["tau"].as_u64().unwrap())
            .map(|&tau| json!({"tau": tau, "y": score(&theta, tau)}))
            .collect();
        app.observe(json!({"study": "r", "trial": t["trial"], "results": results}))
            .await;
    }
}

/// A suggestion without its lease time, which depends on the clock.
fn timeless(mut trial: Value) -> Value {
    trial.as_object_mut().unwrap().remove("lease_expires_at");
    trial
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_restart_keeps_the_history_and_answers_the_same() {
    let app = spawn_app().await;
    app.create_study("r", json!({"checkpoints": true, "initial_design": 3}))
        .await;
    run_trials(&app, 5).await;
    let held = app
        .suggest(json!({"study": "r", "worker": "w"}))
        .await
        .remove(0);
    assert_eq!(held["phase"], "model");

    // A copy of the database as it is now, taken while the first server runs.
    let copy = Arc::new(TempDir::new().unwrap());
    app.store.backup(&db_path(&copy)).await.unwrap();
    let (_, recommended) = app.get("/recommendation?study=r").await;
    let next = app
        .suggest(json!({"study": "r", "worker": "v"}))
        .await
        .remove(0);
    let probe = json!({"study": "r", "points": [{"theta": [0.3, 0.5], "tau": 100}, {"theta": [0.9, -1.0], "tau": 10}]});
    let (_, predicted) = app.post("/predict", probe.clone()).await;
    let (_, model) = app.get("/studies/r/model").await;
    let (_, history) = app.get("/studies/r/observations").await;
    let (_, study) = app.get("/studies/r").await;
    let dir = app.stop().await;

    // Restarted on the same file: the same history and the same answers.
    let app = spawn_in(dir, None).await;
    assert_eq!(app.get("/studies/r/observations").await.1, history);
    assert_eq!(app.get("/studies/r").await.1, study);
    assert_eq!(app.get("/recommendation?study=r").await.1, recommended);
    assert_eq!(app.get("/studies/r/model").await.1, model);
    assert_eq!(app.post("/predict", probe).await.1, predicted);
    // Live trials survive and come back to their workers first.
    let again = app
        .suggest(json!({"study": "r", "worker": "w"}))
        .await
        .remove(0);
    assert_eq!(again, held);
    app.stop().await;

    // Restarted on the copy: the next suggestion is the one the first server gave.
    let restarted = spawn_in(copy, None).await;
    assert_eq!(
        restarted.get("/recommendation?study=r").await.1,
        recommended
    );
    let fresh = restarted
        .suggest(json!({"study": "r", "worker": "v"}))
        .await
        .remove(0);
    assert_eq!(timeless(fresh), timeless(next));
}
