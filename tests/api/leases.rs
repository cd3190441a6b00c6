use std::sync::Arc;
use std::time::Duration;

use besd::trial::ManualClock;
use reqwest::StatusCode;
use serde_json::json;

use crate::helpers::{assert_error, spawn_app, spawn_with_clock};

#[tokio::test]
async fn an_expired_lease_frees_the_trial_and_a_late_result_still_counts() {
    let clock = Arc::new(ManualClock::starting_now());
    let app = spawn_with_clock(clock.clone()).await;
    app.create_study("l", json!({})).await;
    let short = app
        .suggest(json!({"study": "l", "worker": "w1", "lease_seconds": 1}))
        .await[0]
        .clone();
    let long = app.suggest(json!({"study": "l", "worker": "w2"})).await[0].clone();
    assert_ne!(short["trial"], long["trial"]);

    let id = short["trial"].as_i64().unwrap();
    let (status, beat) = app
        .post(&format!("/trials/{id}/heartbeat"), json!({}))
        .await;
    assert_eq!(status, StatusCode::OK, "{beat}");
    assert_eq!(beat["state"], "pending");

    clock.advance(Duration::from_millis(1100));
    let (_, expired) = app.get("/studies/l/trials?state=expired").await;
    assert_eq!(expired["trials"].as_array().unwrap().len(), 1);
    assert_eq!(expired["trials"][0]["trial"], id);
    let (_, study) = app.get("/studies/l").await;
    assert_eq!(study["trials"]["expired"], 1);
    assert_eq!(study["trials"]["pending"], 1);
    assert_error(
        &app.post(&format!("/trials/{id}/heartbeat"), json!({}))
            .await,
        StatusCode::CONFLICT,
        "trial_finished",
    );
    // The worker that lost the lease gets a new trial, not the expired one.
    let fresh = app.suggest(json!({"study": "l", "worker": "w1"})).await[0].clone();
    assert_ne!(fresh["trial"], id);

    // A late result is accepted and completes the trial.
    app.observe(json!({"study": "l", "trial": id, "y": 0.5}))
        .await;
    let (_, study) = app.get("/studies/l").await;
    assert_eq!(study["trials"]["expired"], 0);
    assert_eq!(study["trials"]["complete"], 1);
}

#[tokio::test]
async fn abandon_and_fail_end_a_lease() {
    let app = spawn_app().await;
    app.create_study("l", json!({})).await;
    let trials = app.suggest(json!({"study": "l", "count": 3})).await;
    let ids: Vec<i64> = trials
        .iter()
        .map(|t| t["trial"].as_i64().unwrap())
        .collect();

    let (status, abandoned) = app
        .post(&format!("/trials/{}/abandon", ids[0]), json!({}))
        .await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(abandoned["state"], "abandoned");
    assert_eq!(abandoned["lease_expires_at"], serde_json::Value::Null);
    let (status, failed) = app
        .post(
            &format!("/trials/{}/fail", ids[1]),
            json!({"reason": "out of memory"}),
        )
        .await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(failed["state"], "failed");
    assert_eq!(failed["reason"], "out of memory");
    let bare = app
        .send(app.request(reqwest::Method::POST, &format!("/trials/{}/fail", ids[2])))
        .await;
    assert_eq!(bare.0, StatusCode::OK, "{}", bare.1);
    assert_eq!(bare.1["reason"], serde_json::Value::Null);
    for (path, id) in [("abandon", ids[0]), ("fail", ids[1]), ("heartbeat", ids[1])] {
        assert_error(
            &app.post(&format!("/trials/{id}/{path}"), json!({})).await,
            StatusCode::CONFLICT,
            "trial_finished",
        );
    }
    app.observe(json!({"study": "l", "trial": ids[2], "y": 1.0}))
        .await;
    assert_error(
        &app.post(&format!("/trials/{}/abandon", ids[2]), json!({}))
            .await,
        StatusCode::CONFLICT,
        "trial_finished",
    );
    // A late result for an abandoned trial is still data.
    app.observe(json!({"study": "l", "trial": ids[0], "y": 2.0}))
        .await;
    let (_, listed) = app.get("/studies/l/trials").await;
    let states: Vec<_> = listed["trials"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["state"].clone())
        .collect();
    assert_eq!(
        states,
        vec![json!("complete"), json!("failed"), json!("complete")]
    );
}
