use std::sync::Arc;
use std::time::Duration;

use besd::trial::ManualClock;
use reqwest::StatusCode;
use serde_json::{json, Value};

use crate::helpers::{score, spawn_with_clock, theta_of, TestApp};

/// Three studies with the same spec, seed and history: suggestions are a function of
/// (seed, n, number of trials) and the model, so they differ only by what each study does
/// with its first trial.
async fn twin(app: &TestApp, name: &str) {
    app.create_study(name, json!({"seed": 11})).await;
    for i in 0..8 {
        let theta = [
            (i as f64 + 0.5) / 8.0,
            -1.5 + 3.0 * ((i * 3) % 8) as f64 / 7.0,
        ];
        let tau = [10, 30, 100][i % 3];
        app.observe(json!({"study": name, "theta": theta, "tau": tau, "y": score(&theta, tau)}))
            .await;
    }
    // The initial design is made of trials: run it.
    for t in app
        .suggest(json!({"study": name, "worker": "init", "count": 3}))
        .await
    {
        let y = score(&theta_of(&t), t["tau"].as_u64().unwrap());
        app.observe(json!({"study": name, "trial": t["trial"], "y": y}))
            .await;
    }
}

async fn pending(app: &TestApp, study: &str) -> Vec<Value> {
    let (status, answer) = app
        .get(&format!("/studies/{study}/trials?state=pending"))
        .await;
    assert_eq!(status, StatusCode::OK, "{answer}");
    answer["trials"].as_array().unwrap().clone()
}

/// A worker dies holding a trial: its lease runs out, the trial stops being a fantasy (the
/// next suggestion is exactly that of a study whose trial was abandoned, and not that of a
/// study where it is still pending), the study goes on, and the dead worker's late result
/// still counts.
#[tokio::test]
async fn a_dead_workers_trial_expires_and_stops_being_a_fantasy() {
    let clock = Arc::new(ManualClock::starting_now());
    let app = spawn_with_clock(clock.clone()).await;
    for name in ["expired", "pending", "abandoned"] {
        twin(&app, name).await;
    }
    let first = |name: &'static str, lease: u64| {
        let app = &app;
        async move {
            app.suggest(json!({"study": name, "worker": "dies", "lease_seconds": lease}))
                .await[0]
                .clone()
        }
    };
    let expired = first("expired", 1).await;
    let pending_trial = first("pending", 3600).await;
    let abandoned = first("abandoned", 3600).await;
    assert_eq!(expired["phase"], "model", "{expired}");
    for other in [&pending_trial, &abandoned] {
        assert_eq!(
            (&other["theta"], &other["tau"]),
            (&expired["theta"], &expired["tau"])
        );
    }
    let (status, _) = app
        .post(
            &format!("/trials/{}/abandon", abandoned["trial"]),
            json!({}),
        )
        .await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(pending(&app, "abandoned").await.len(), 0);
    assert_eq!(pending(&app, "expired").await.len(), 1);

    clock.advance(Duration::from_millis(1100));
    assert_eq!(pending(&app, "expired").await.len(), 0);
    assert_eq!(pending(&app, "pending").await.len(), 1);
    let (_, study) = app.get("/studies/expired").await;
    assert_eq!(study["trials"]["expired"], 1, "{study}");

    let next = |name: &'static str| {
        let app = &app;
        async move { app.suggest(json!({"study": name, "worker": "alive"})).await[0].clone() }
    };
    let after_expiry = next("expired").await;
    let after_abandon = next("abandoned").await;
    let beside_pending = next("pending").await;
    assert_ne!(after_expiry["trial"], expired["trial"]);
    assert_eq!(
        (&after_expiry["theta"], &after_expiry["tau"]),
        (&after_abandon["theta"], &after_abandon["tau"]),
        "an expired trial should weigh exactly as an abandoned one"
    );
    assert_ne!(
        (&after_expiry["theta"], &after_expiry["tau"]),
        (&beside_pending["theta"], &beside_pending["tau"]),
        "an expired trial is still treated as a pending fantasy"
    );

    // The dead worker's result arrives late: it counts, and the study continues.
    let theta: Vec<f64> = serde_json::from_value(expired["theta"].clone()).unwrap();
    let answer = app
        .observe(json!({"study": "expired", "trial": expired["trial"],
                        "y": score(&theta, expired["tau"].as_u64().unwrap())}))
        .await;
    assert_eq!(answer["n"], 12);
    let (_, study) = app.get("/studies/expired").await;
    assert_eq!(study["trials"]["expired"], 0, "{study}");
    assert_eq!(study["trials"]["complete"], 4, "{study}");
    let more = app
        .suggest(json!({"study": "expired", "worker": "alive", "count": 2}))
        .await;
    assert_eq!(
        more[0]["trial"], after_expiry["trial"],
        "live trials come back first"
    );
    assert_eq!(more.len(), 2);
}
