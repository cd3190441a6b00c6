use reqwest::{Method, StatusCode};
use serde_json::json;

use crate::helpers::{assert_error, spawn_app, theta_of};

#[tokio::test]
async fn identical_repeats_are_no_ops_and_conflicts_are_409() {
    let app = spawn_app().await;
    app.create_study("o", json!({})).await;
    let trial = app.suggest(json!({"study": "o"})).await[0].clone();
    let post = json!({"study": "o", "trial": trial["trial"], "y": 1.25, "y_var": 0.5});
    let first = app.observe(post.clone()).await;
    assert_eq!(first["n"], 1);
    // Another observation, so the repeat's n is not just "the current count".
    app.observe(json!({"study": "o", "theta": [0.1, 0.1], "tau": 10, "y": 3.0}))
        .await;
    let again = app.observe(post.clone()).await;
    assert_eq!(again, first);
    let mut conflicting = post.clone();
    conflicting["y"] = json!(1.5);
    assert_error(
        &app.post("/observe", conflicting).await,
        StatusCode::CONFLICT,
        "conflicting_result",
    );
    let mut other_var = post;
    other_var["y_var"] = json!(0.25);
    assert_error(
        &app.post("/observe", other_var).await,
        StatusCode::CONFLICT,
        "conflicting_result",
    );
    let (_, history) = app.get("/studies/o/observations").await;
    assert_eq!(history["observations"].as_array().unwrap().len(), 2);
    let (_, study) = app.get("/studies/o").await;
    assert_eq!(study["trials"]["complete"], 1);
}

#[tokio::test]
async fn checkpoint_results_one_at_a_time_or_all_at_once() {
    let app = spawn_app().await;
    app.create_study("c", json!({"checkpoints": true, "costs": [1.0, 2.0, 5.0]}))
        .await;
    let trials = app.suggest(json!({"study": "c", "count": 2})).await;
    assert!(
        trials.iter().all(|t| t["tau"] == 100),
        "with checkpoints the design runs to τ_max"
    );
    let (a, b) = (&trials[0]["trial"], &trials[1]["trial"]);

    // One budget at a time: the trial stays pending until its own budget.
    app.observe(json!({"study": "c", "trial": a, "tau": 10, "y": 3.0}))
        .await;
    let (_, listed) = app
        .get(&format!(
            "/studies/c/trials?after={}&limit=1",
            a.as_i64().unwrap() - 1
        ))
        .await;
    assert_eq!(listed["trials"][0]["state"], "pending");
    let r = app
        .observe(json!({"study": "c", "trial": a, "results": [{"tau": 10, "y": 3.0}, {"tau": 30, "y": 2.0}, {"tau": 100, "y": 1.0, "y_var": 0.1}]}))
        .await;
    assert_eq!(r["observations"].as_array().unwrap().len(), 3);
    assert_eq!(r["n"], 3);
    // All at once.
    app.observe(json!({"study": "c", "trial": b, "results": [{"tau": 30, "y": 2.5}, {"tau": 100, "y": 1.5}]}))
        .await;

    let (_, listed) = app.get("/studies/c/trials?state=complete").await;
    let listed = listed["trials"].as_array().unwrap().clone();
    assert_eq!(listed.len(), 2);
    let taus: Vec<_> = listed[0]["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["tau"].clone())
        .collect();
    assert_eq!(taus, vec![json!(10), json!(30), json!(100)]);
    assert_eq!(listed[0]["results"][2]["y_var"], 0.1);
    assert_eq!(listed[0]["lease_expires_at"], serde_json::Value::Null);

    // Each completed trial costs its budget once, however many checkpoints it reported.
    let (_, study) = app.get("/studies/c").await;
    assert_eq!(study["n_observations"], 5);
    assert_eq!(study["cumulative_cost"], 10.0);
    assert_eq!(study["cost_by_budget"][2]["completed_trials"], 2);
}

#[tokio::test]
async fn results_above_the_trials_budget_are_422() {
    let app = spawn_app().await;
    app.create_study("t", json!({})).await;
    let trials = app.suggest(json!({"study": "t", "count": 3})).await;
    let small = trials
        .iter()
        .find(|t| t["tau"] == 10)
        .expect("the design covers every budget");
    let answer = app
        .post(
            "/observe",
            json!({"study": "t", "trial": small["trial"], "tau": 30, "y": 1.0}),
        )
        .await;
    assert_error(&answer, StatusCode::UNPROCESSABLE_ENTITY, "tau_above_trial");
    let answer = app
        .post("/observe", json!({"study": "t", "trial": small["trial"], "results": [{"tau": 10, "y": 1.0}, {"tau": 100, "y": 1.0}]}))
        .await;
    assert_error(&answer, StatusCode::UNPROCESSABLE_ENTITY, "tau_above_trial");
    let (_, study) = app.get("/studies/t").await;
    assert_eq!(
        study["n_observations"], 0,
        "a rejected post stores nothing, not even its first result"
    );
}

#[tokio::test]
async fn imports_are_replicates_and_export_as_csv() {
    let app = spawn_app().await;
    app.create_study("i", json!({"space": [{"name": "lr", "low": 0.0, "high": 1.0}, {"name": "gamma, discount", "low": -2.0, "high": 2.0}]})).await;
    let post = json!({"study": "i", "theta": [0.25, -1.0], "tau": 30, "y": 0.5});
    let a = app.observe(post.clone()).await;
    let b = app.observe(post).await;
    assert_ne!(a["observations"], b["observations"]);
    assert_eq!(b["n"], 2);
    app.observe(json!({"study": "i", "theta": [1.0, 2.0], "tau": 100, "y": -3.5, "y_var": 0.01}))
        .await;
    let (_, study) = app.get("/studies/i").await;
    assert_eq!(
        study["cumulative_cost"], 160.0,
        "an import costs its budget's cost"
    );

    let response = app
        .request(Method::GET, "/studies/i/observations?format=csv")
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::OK);
    assert!(response.headers()["content-type"]
        .to_str()
        .unwrap()
        .starts_with("text/csv"));
    let csv = response.text().await.unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "id,trial,lr,\"gamma, discount\",tau,y,y_var,created_at"
    );
    assert_eq!(lines.len(), 4);
    let last: Vec<&str> = lines[3].split(',').collect();
    assert_eq!(&last[1..7], &["", "1", "2", "100", "-3.5", "0.01"]);
    assert!(
        lines[1].split(',').nth(6) == Some(""),
        "no y_var posted: empty field"
    );

    // JSON pagination.
    let (_, page) = app.get("/studies/i/observations?limit=2").await;
    let page = page["observations"].as_array().unwrap().clone();
    assert_eq!(page.len(), 2);
    assert_eq!(page[0]["trial"], serde_json::Value::Null);
    let after = page[1]["id"].as_i64().unwrap();
    let (_, rest) = app
        .get(&format!("/studies/i/observations?after={after}"))
        .await;
    let rest = rest["observations"].as_array().unwrap().clone();
    assert_eq!(rest.len(), 1);
    assert_eq!(theta_of(&rest[0]), vec![1.0, 2.0]);
    assert_eq!(rest[0]["y"], -3.5);
}
