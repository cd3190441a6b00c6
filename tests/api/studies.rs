use reqwest::{Method, StatusCode};
use serde_json::json;

use crate::helpers::{assert_error, spawn_app};

#[tokio::test]
async fn create_fills_defaults_and_identical_repeats_are_200() {
    let app = spawn_app().await;
    let created = app.create_study("s1", json!({})).await;
    assert_eq!(created["name"], "s1");
    assert_eq!(created["costs"], json!([10.0, 30.0, 100.0]));
    assert_eq!(created["strategy"], "besd");
    assert_eq!(created["seed"], 0);
    assert_eq!(created["lease_seconds"], 3600);
    assert_eq!(created["checkpoints"], false);
    assert_eq!(created["n_observations"], 0);
    assert_eq!(created["cumulative_cost"], 0.0);
    assert!(created["created_at"].as_str().unwrap().ends_with('Z'));

    // The same spec with the defaults spelt out is identical.
    let same = json!({
        "name": "s1",
        "space": [{"name": "x", "low": 0.0, "high": 1.0}, {"name": "y", "low": -2.0, "high": 2.0}],
        "budgets": [10, 30, 100], "costs": [10.0, 30.0, 100.0], "goal": "minimize",
        "strategy": "besd", "initial_design": 3, "seed": 0, "lease_seconds": 3600,
    });
    let (status, body) = app.post("/studies", same.clone()).await;
    assert_eq!(status, StatusCode::OK, "{body}");
    assert_eq!(body, created);

    let mut other = same;
    other["seed"] = json!(7);
    assert_error(
        &app.post("/studies", other).await,
        StatusCode::CONFLICT,
        "study_exists",
    );
}

#[tokio::test]
async fn a_new_study_starts_cost_aware_unless_it_names_a_size() {
    let app = spawn_app().await;
    let body = json!({
        "name": "lab", "space": [{"name": "x", "low": 0.0, "high": 1.0}],
        "budgets": [10, 30, 100], "goal": "minimize",
    });
    let (status, created) = app.post("/studies", body.clone()).await;
    assert_eq!(status, StatusCode::CREATED, "{created}");
    assert_eq!(created["initial_design"], "cost_aware");
    let mut odd = body.clone();
    odd["initial_design"] = json!(2.5);
    let answer = app.post("/studies", odd).await;
    assert_error(&answer, StatusCode::UNPROCESSABLE_ENTITY, "invalid_request");
    let message = answer.1["error"]["message"].as_str().unwrap();
    assert!(
        message.contains("initial_design") && message.contains("cost_aware"),
        "{message}"
    );
    let mut spelt = body.clone();
    spelt["initial_design"] = json!("cost_aware");
    assert_eq!(app.post("/studies", spelt).await.0, StatusCode::OK);
    let mut sized = body;
    sized["initial_design"] = json!(4);
    assert_error(
        &app.post("/studies", sized).await,
        StatusCode::CONFLICT,
        "study_exists",
    );
    // `space`, like the paper's kernel, is left out of the spec as stored before the field.
    assert!(created["recommend_from"].is_null(), "{created}");
    // A checkpointed study recommends among its long runs; only besd has the choice.
    let mut grid = json!({
        "name": "grid", "space": [{"name": "x", "low": 0.0, "high": 1.0}],
        "budgets": [10, 30, 100], "goal": "minimize", "checkpoints": true,
    });
    let (status, g) = app.post("/studies", grid.clone()).await;
    assert_eq!(status, StatusCode::CREATED, "{g}");
    assert_eq!(g["recommend_from"], "long_runs");
    grid["name"] = json!("grid-ei");
    grid["strategy"] = json!("ei");
    grid["recommend_from"] = json!("long_runs");
    let answer = app.post("/studies", grid).await;
    assert_error(&answer, StatusCode::UNPROCESSABLE_ENTITY, "invalid_spec");
    assert!(answer.1["error"]["message"]
        .as_str()
        .unwrap()
        .contains("besd"));
    // d + 1 = 2 points, at least 3: three at τ₁, then ⌊3·10/30⌋ = 1 of them at 30 and none
    // at 100, a run there costing more than the three at 10.
    let trials = app.suggest(json!({"study": "lab", "count": 4})).await;
    let taus: Vec<u64> = trials.iter().map(|t| t["tau"].as_u64().unwrap()).collect();
    assert_eq!(taus, vec![10, 10, 10, 30]);
    assert_eq!(trials[0]["theta"], trials[3]["theta"]);
}

#[tokio::test]
async fn show_list_and_delete() {
    let app = spawn_app().await;
    app.create_study("b", json!({})).await;
    app.create_study("a", json!({"goal": "maximize", "task": "gw10"}))
        .await;
    let (status, list) = app.get("/studies").await;
    assert_eq!(status, StatusCode::OK);
    let names: Vec<_> = list["studies"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].clone())
        .collect();
    assert_eq!(names, vec![json!("a"), json!("b")]);
    let (status, a) = app.get("/studies/a").await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(a["task"], "gw10");
    assert_eq!(a["goal"], "maximize");

    app.suggest(json!({"study": "a", "count": 2})).await;
    let response = app
        .request(Method::DELETE, "/studies/a")
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::NO_CONTENT);
    assert_error(
        &app.get("/studies/a").await,
        StatusCode::NOT_FOUND,
        "study_not_found",
    );
    assert_error(
        &app.send(app.request(Method::DELETE, "/studies/a")).await,
        StatusCode::NOT_FOUND,
        "study_not_found",
    );
    // The name is free again, with a fresh history.
    let again = app.create_study("a", json!({})).await;
    assert_eq!(again["trials"]["pending"], 0);
}

#[tokio::test]
async fn invalid_specifications_are_422() {
    let app = spawn_app().await;
    let base = json!({
        "name": "ok", "space": [{"name": "x", "low": 0.0, "high": 1.0}],
        "budgets": [1, 2], "goal": "minimize",
    });
    let with = |k: &str, v: serde_json::Value| {
        let mut b = base.clone();
        b[k] = v;
        b
    };
    for (body, code) in [
        (with("name", json!("a/b")), "invalid_name"),
        (with("name", json!("..")), "invalid_name"),
        (with("name", json!("x".repeat(65))), "invalid_name"),
        (with("name", json!("")), "invalid_name"),
        (with("budgets", json!([2, 1])), "invalid_spec"),
        (with("budgets", json!([])), "invalid_spec"),
        (with("costs", json!([1.0])), "invalid_spec"),
        (with("costs", json!([1.0, -1.0])), "invalid_spec"),
        (with("space", json!([])), "invalid_spec"),
        (
            with("space", json!([{"name": "x", "low": 1.0, "high": 0.0}])),
            "invalid_spec",
        ),
        (with("initial_design", json!(0)), "invalid_spec"),
        (with("initial_design", json!("few")), "invalid_request"),
        (with("initial_design", json!(-1)), "invalid_request"),
        (with("lease_seconds", json!(0)), "invalid_lease"),
        (with("goal", json!("minimise")), "invalid_request"),
        (with("strategy", json!("magic")), "invalid_request"),
        (with("budgets", json!([1.5, 2])), "invalid_request"),
        (with("budgets", json!("1,2")), "invalid_request"),
        (with("colour", json!("red")), "invalid_request"),
    ] {
        let answer = app.post("/studies", body.clone()).await;
        assert_error(&answer, StatusCode::UNPROCESSABLE_ENTITY, code);
    }
    let mut missing = base.clone();
    missing.as_object_mut().unwrap().remove("goal");
    let answer = app.post("/studies", missing).await;
    assert_error(&answer, StatusCode::UNPROCESSABLE_ENTITY, "invalid_request");
    assert!(answer.1["error"]["message"]
        .as_str()
        .unwrap()
        .contains("goal"));
    let (_, list) = app.get("/studies").await;
    assert_eq!(
        list["studies"],
        json!([]),
        "a rejected create stores nothing"
    );
}

/// Budgets may be any u64; one beyond i64::MAX is stored as its bit pattern and must come
/// back whole in the summary, from the read pool and from the writer (an identical repeat).
#[tokio::test]
async fn a_budget_beyond_i64_max_is_counted() {
    let app = spawn_app().await;
    let spec = json!({"budgets": [1, u64::MAX], "costs": [1.0, 2.0]});
    app.create_study("s", spec.clone()).await;
    app.observe(json!({"study": "s", "theta": [0.5, 0.5], "tau": u64::MAX, "y": 1.0}))
        .await;
    let (status, shown) = app.get("/studies/s").await;
    assert_eq!(status, StatusCode::OK, "{shown}");
    let top = json!({"tau": u64::MAX, "unit_cost": 2.0, "completed_trials": 0, "imports": 1, "cost": 2.0});
    assert_eq!(shown["cost_by_budget"][1], top);
    assert_eq!(shown["cumulative_cost"], 2.0);

    let mut repeat = json!({
        "name": "s",
        "space": [{"name": "x", "low": 0.0, "high": 1.0}, {"name": "y", "low": -2.0, "high": 2.0}],
        "goal": "minimize", "initial_design": 3,
    });
    for (k, v) in spec.as_object().unwrap() {
        repeat[k] = v.clone();
    }
    let (status, again) = app.post("/studies", repeat).await;
    assert_eq!(status, StatusCode::OK, "{again}");
    assert_eq!(again["cost_by_budget"][1], top);
}
