//! Moving a study: the export of one server imported into another (its own database) answers
//! exactly as the original, and a damaged, foreign or clashing document changes nothing.

use reqwest::{Method, StatusCode};
use serde_json::{json, Value};

use crate::helpers::{assert_error, score, spawn_app, spawn_with_token, theta_of, TestApp};

/// A study past its initial design, with a model fitted, one trial still leased and one queued.
async fn a_study_with_history(app: &TestApp) {
    app.create_study("moved", json!({"seed": 11})).await;
    for _ in 0..4 {
        for trial in app.suggest(json!({"study": "moved", "count": 2})).await {
            let tau = trial["tau"].as_u64().unwrap();
            let y = score(&theta_of(&trial), tau);
            app.observe(json!({"study": "moved", "trial": trial["trial"], "y": y, "y_var": 0.01}))
                .await;
        }
    }
    app.observe(json!({"study": "moved", "theta": [0.2, 0.1], "tau": 30, "y": 0.7}))
        .await;
    let (status, _) = app.get("/recommendation?study=moved").await;
    assert_eq!(status, StatusCode::OK);
    app.suggest(json!({"study": "moved", "worker": "w1"})).await;
    let (status, body) = app
        .post(
            "/trials",
            json!({"study": "moved", "theta": [0.5, 0.5], "tau": 100}),
        )
        .await;
    assert_eq!(status, StatusCode::CREATED, "{body}");
}

fn without_ids(mut trials: Value) -> Value {
    for t in trials.as_array_mut().unwrap() {
        t.as_object_mut().unwrap().remove("trial");
    }
    trials
}

#[tokio::test]
async fn an_imported_study_answers_as_the_original() {
    let old = spawn_with_token("old-server-secret").await;
    a_study_with_history(&old).await;
    let (status, doc) = old.get("/studies/moved/export").await;
    assert_eq!(status, StatusCode::OK, "{doc}");
    assert_eq!(
        (doc["format"].as_str(), doc["version"].as_u64()),
        (Some("besd-study"), Some(1))
    );
    assert!(!doc.to_string().contains("old-server-secret"));
    assert!(
        !doc["fits"].as_array().unwrap().is_empty(),
        "persisted fits travel"
    );
    assert!(!doc["recommendations"].as_array().unwrap().is_empty());
    let states: Vec<&str> = doc["trials"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["state"].as_str().unwrap())
        .collect();
    assert!(
        states.contains(&"pending") && states.contains(&"queued"),
        "{states:?}"
    );

    let new = spawn_app().await;
    let (status, created) = new.post("/studies/import", doc.clone()).await;
    assert_eq!(status, StatusCode::CREATED, "{created}");
    assert_eq!(created["name"], "moved");
    // Exported again, the copy is the same document but for the ids each server gave.
    let (_, again) = new.get("/studies/moved/export").await;
    for part in ["spec", "fits", "recommendations", "name", "created_at"] {
        assert_eq!(again[part], doc[part], "{part}");
    }
    assert_eq!(
        again["observations"].as_array().unwrap().len(),
        doc["observations"].as_array().unwrap().len()
    );

    for path in [
        "/recommendation?study=moved",
        "/studies/moved",
        "/studies/moved/model",
    ] {
        assert_eq!(old.get(path).await, new.get(path).await, "{path}");
    }
    let (_, old_trials) = old.get("/studies/moved/trials").await;
    let (_, new_trials) = new.get("/studies/moved/trials").await;
    assert_eq!(
        without_ids(old_trials["trials"].clone()),
        without_ids(new_trials["trials"].clone())
    );
    // The next suggestions: the queued trial first, then the model's choice.
    for _ in 0..2 {
        let a = old.suggest(json!({"study": "moved", "worker": "w2"})).await;
        let b = new.suggest(json!({"study": "moved", "worker": "w2"})).await;
        assert_eq!(a.len(), b.len());
        for (a, b) in a.iter().zip(&b) {
            assert_eq!(a["theta"], b["theta"]);
            assert_eq!((&a["tau"], &a["phase"]), (&b["tau"], &b["phase"]));
            assert_eq!(a["acquisition"], b["acquisition"]);
        }
    }
}

#[tokio::test]
async fn a_bad_document_or_a_taken_name_changes_nothing() {
    let app = spawn_app().await;
    a_study_with_history(&app).await;
    let (_, doc) = app.get("/studies/moved/export").await;
    let before = app.get("/studies").await;

    let clash = app.post("/studies/import", doc.clone()).await;
    assert_error(&clash, StatusCode::CONFLICT, "study_exists");

    let mut foreign = doc.clone();
    foreign["version"] = json!(2);
    let refused = app.post("/studies/import?name=copy", foreign).await;
    assert_error(
        &refused,
        StatusCode::UNPROCESSABLE_ENTITY,
        "unsupported_export",
    );
    assert!(refused.1["error"]["message"]
        .as_str()
        .unwrap()
        .contains("version 2"));

    let mut damaged = Vec::new();
    let mut missing = doc.clone();
    missing["trials"][0].as_object_mut().unwrap().remove("tau");
    damaged.push(missing);
    let mut orphan = doc.clone();
    orphan["observations"][0]["trial"] = json!(999_999);
    damaged.push(orphan);
    let mut outside = doc.clone();
    outside["observations"][1]["theta"] = json!([7.0, 0.0]);
    damaged.push(outside);
    let mut state = doc.clone();
    state["trials"][1]["state"] = json!("expired");
    damaged.push(state);
    let mut fit = doc.clone();
    fit["fits"][0] = json!({"fit": {"nonsense": true}, "fitted_at": 1});
    damaged.push(fit);
    // A fit whose L has more entries than its form: readable, but no kernel can use it.
    let mut short = doc.clone();
    short["fits"][0]["fit"]["tau_cholesky"] = json!([0.9, 0.1, 0.5, 0.2]);
    damaged.push(short);
    let mut seq = doc.clone();
    seq["observations"][2]["seq"] = json!(99);
    damaged.push(seq);
    for bad in damaged {
        let refused = app.post("/studies/import?name=copy", bad).await;
        assert_error(&refused, StatusCode::UNPROCESSABLE_ENTITY, "invalid_export");
    }
    let bad_name = app
        .post("/studies/import?name=no%20spaces", doc.clone())
        .await;
    assert_error(&bad_name, StatusCode::UNPROCESSABLE_ENTITY, "invalid_name");
    assert_eq!(app.get("/studies").await, before, "nothing changed");
    let (status, _) = app.get("/studies/copy").await;
    assert_eq!(status, StatusCode::NOT_FOUND);

    // Under a new name it is a second, independent copy.
    let (status, copy) = app.post("/studies/import?name=copy", doc.clone()).await;
    assert_eq!(status, StatusCode::CREATED, "{copy}");
    assert_eq!(
        app.get("/recommendation?study=copy").await.1["theta"],
        app.get("/recommendation?study=moved").await.1["theta"]
    );
    let (status, _) = app
        .send(app.request(Method::DELETE, "/studies/moved"))
        .await;
    assert_eq!(status, StatusCode::NO_CONTENT);
    let (status, _) = app.get("/studies/copy").await;
    assert_eq!(status, StatusCode::OK);
}
