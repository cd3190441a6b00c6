use serde_json::json;

use crate::helpers::{score, spawn_app, spawn_in, theta_of};

#[tokio::test]
async fn a_restart_keeps_the_history_and_answers_the_same() {
    let app = spawn_app().await;
    app.create_study("r", json!({"checkpoints": true, "initial_design": 5}))
        .await;
    for _ in 0..4 {
        let t = app
            .suggest(json!({"study": "r", "worker": "w"}))
            .await
            .remove(0);
        let theta = theta_of(&t);
        let results: Vec<_> = [10, 30, 100]
            .iter()
            .map(|&tau| json!({"tau": tau, "y": score(&theta, tau)}))
            .collect();
        app.observe(json!({"study": "r", "trial": t["trial"], "results": results}))
            .await;
    }
    let pending = app
        .suggest(json!({"study": "r", "worker": "w"}))
        .await
        .remove(0);
    let probe = json!({"study": "r", "points": [{"theta": [0.3, 0.5], "tau": 100}, {"theta": [0.9, -1.0], "tau": 10}]});
    let (_, predicted) = app.post("/predict", probe.clone()).await;
    let (_, model) = app.get("/studies/r/model").await;
    let (_, history) = app.get("/studies/r/observations").await;
    let (_, study) = app.get("/studies/r").await;
    let dir = app.stop().await;

    let app = spawn_in(dir, None).await;
    let (_, history2) = app.get("/studies/r/observations").await;
    assert_eq!(history2, history);
    let (_, study2) = app.get("/studies/r").await;
    assert_eq!(study2, study);
    let (_, model2) = app.get("/studies/r/model").await;
    assert_eq!(model2, model);
    let (_, predicted2) = app.post("/predict", probe).await;
    assert_eq!(predicted2, predicted);
    // The worker's live trial survives the restart and comes back first.
    let again = app
        .suggest(json!({"study": "r", "worker": "w"}))
        .await
        .remove(0);
    assert_eq!(again, pending);
}
