use std::collections::HashSet;
use std::sync::Arc;

use serde_json::json;

use crate::helpers::{spawn_app, theta_of};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sixteen_concurrent_workers_get_sixteen_different_trials() {
    let app = Arc::new(spawn_app().await);
    app.create_study("p", json!({"initial_design": 10})).await;
    let mut calls = tokio::task::JoinSet::new();
    for w in 0..16 {
        let app = app.clone();
        calls.spawn(async move {
            app.suggest(json!({"study": "p", "worker": format!("w{w}")}))
                .await
                .remove(0)
        });
    }
    let trials = calls.join_all().await;
    let ids: HashSet<i64> = trials
        .iter()
        .map(|t| t["trial"].as_i64().unwrap())
        .collect();
    assert_eq!(ids.len(), 16);
    let points: HashSet<String> = trials
        .iter()
        .map(|t| format!("{:?}@{}", theta_of(t), t["tau"]))
        .collect();
    assert_eq!(points.len(), 16, "no two pending trials alike");
    let (_, study) = app.get("/studies/p").await;
    assert_eq!(study["trials"]["pending"], 16);
}

#[tokio::test]
async fn a_worker_gets_its_live_trials_back_first_and_enqueued_trials_go_next() {
    let app = spawn_app().await;
    app.create_study("q", json!({})).await;
    let held = app
        .suggest(json!({"study": "q", "worker": "a", "count": 2}))
        .await;
    let again = app
        .suggest(json!({"study": "q", "worker": "a", "count": 3}))
        .await;
    assert_eq!(again[..2], held[..]);
    assert_eq!(
        again[0]["lease_expires_at"], held[0]["lease_expires_at"],
        "no extension"
    );
    assert!(!held.contains(&again[2]));

    let (status, queued) = app
        .post(
            "/trials",
            json!({"study": "q", "theta": [0.125, -0.5], "tau": 30}),
        )
        .await;
    assert_eq!(status, reqwest::StatusCode::CREATED, "{queued}");
    assert_eq!(queued["state"], "queued");
    let next = app.suggest(json!({"study": "q", "worker": "b"})).await;
    assert_eq!(next[0]["trial"], queued["trial"]);
    assert_eq!(next[0]["phase"], "user");
    assert_eq!(theta_of(&next[0]), vec![0.125, -0.5]);
    assert_eq!(next[0]["tau"], 30);
    let (_, listed) = app.get("/studies/q/trials?state=pending").await;
    assert_eq!(listed["trials"].as_array().unwrap().len(), 4);
}
