use reqwest::StatusCode;
use serde_json::json;

use crate::helpers::{score, spawn_app, theta_of};

/// Create → suggest → observe, round after round, then ask what is best and what it cost.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_whole_loop() {
    let app = spawn_app().await;
    app.create_study(
        "loop",
        json!({"checkpoints": true, "initial_design": 4, "costs": [1.0, 3.0, 10.0]}),
    )
    .await;
    let mut phases = Vec::new();
    for _ in 0..7 {
        let t = app
            .suggest(json!({"study": "loop", "worker": "w"}))
            .await
            .remove(0);
        phases.push(t["phase"].as_str().unwrap().to_string());
        let theta = theta_of(&t);
        let tau = t["tau"].as_u64().unwrap();
        let results: Vec<_> = [10, 30, 100]
            .into_iter()
            .filter(|&b| b <= tau)
            .map(|b| json!({"tau": b, "y": score(&theta, b), "y_var": 0.0001}))
            .collect();
        app.observe(json!({"study": "loop", "trial": t["trial"], "results": results}))
            .await;
        if t["phase"] == "model" {
            assert!(t["acquisition"].as_f64().is_some_and(|a| a >= 0.0), "{t}");
        }
    }
    assert_eq!(&phases[..4], &["initial"; 4]);
    assert!(phases[4..].iter().all(|p| p == "model"), "{phases:?}");

    let (status, rec) = app.get("/recommendation?study=loop").await;
    assert_eq!(status, StatusCode::OK, "{rec}");
    let theta = theta_of(&rec);
    assert!(
        (0.0..=1.0).contains(&theta[0]) && (-2.0..=2.0).contains(&theta[1]),
        "{rec}"
    );
    assert_eq!(rec["tau"], 100);
    // A checkpointed study recommends among its long runs, so θ* is one that ran to at least
    // 50 of the budgets 10, 30 and 100: here, to 100.
    assert_eq!(rec["rule"], "posterior_mean_argmax_long_runs");
    let (_, observations) = app.get("/studies/loop/observations").await;
    assert!(
        observations["observations"]
            .as_array()
            .unwrap()
            .iter()
            .any(|o| o["tau"] == 100 && o["theta"] == rec["theta"]),
        "{rec}"
    );
    assert!(rec["std"].as_f64().is_some_and(|s| s >= 0.0));
    assert!(
        rec["best_gain_per_cost"].as_f64().is_some_and(|g| g >= 0.0),
        "{rec}"
    );
    assert_eq!(rec["best_observed"]["tau"], 100);
    let (_, study) = app.get("/studies/loop").await;
    assert_eq!(rec["cumulative_cost"], study["cumulative_cost"]);
    assert!(rec["cumulative_cost"].as_f64().unwrap() > 0.0);
    assert_eq!(rec["n"], study["n_observations"]);

    let (status, model) = app.get("/studies/loop/model").await;
    assert_eq!(status, StatusCode::OK, "{model}");
    assert_eq!(model["tau_scale"], 100.0);
    assert_eq!(model["length_scales"].as_array().unwrap().len(), 2);
    assert!(
        model["fitted_at"]
            .as_str()
            .is_some_and(|t| t.ends_with('Z')),
        "{model}"
    );

    let points = json!([{"theta": [0.3, 0.5], "tau": 100}, {"theta": [0.9, -1.5], "tau": 10}]);
    let (status, predicted) = app
        .post("/predict", json!({"study": "loop", "points": points}))
        .await;
    assert_eq!(status, StatusCode::OK, "{predicted}");
    assert_eq!(predicted["mean"].as_array().unwrap().len(), 2);
    assert!(predicted["variance"][0].as_f64().unwrap() >= 0.0);
    let (status, acq) = app
        .post(
            "/acquisition",
            json!({"study": "loop", "points": points, "discretization": [[0.3, 0.5], [0.5, 0.0]]}),
        )
        .await;
    assert_eq!(status, StatusCode::OK, "{acq}");
    let (gis, per_cost) = (
        acq["gis"].as_array().unwrap(),
        acq["gis_per_cost"].as_array().unwrap(),
    );
    assert_eq!(gis.len(), 2);
    // The second point runs at τ = 10, whose cost is 1.
    assert_eq!(gis[1], per_cost[1]);
    assert!((gis[0].as_f64().unwrap() / 10.0 - per_cost[0].as_f64().unwrap()).abs() < 1e-12);
}
