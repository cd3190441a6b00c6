use std::sync::Arc;
use std::time::Duration;

use besd::trial::ManualClock;
use reqwest::{Method, StatusCode};
use serde_json::{json, Value};

use crate::helpers::{assert_error, spawn_app, spawn_with_clock, TestApp};

async fn post_keyed(app: &TestApp, path: &str, key: &str, body: Value) -> (StatusCode, Value) {
    app.send(
        app.request(Method::POST, path)
            .header("idempotency-key", key)
            .json(&body),
    )
    .await
}

#[tokio::test]
async fn a_retried_import_is_stored_once() {
    let app = spawn_app().await;
    app.create_study("k", json!({})).await;
    let body = json!({"study": "k", "theta": [0.5, 0.5], "tau": 10, "y": 2.0});
    let first = post_keyed(&app, "/observe", "obs-1", body.clone()).await;
    assert_eq!(first.0, StatusCode::OK);
    // The same body with its keys in another order is the same JSON.
    let reordered = json!({"y": 2.0, "tau": 10, "theta": [0.5, 0.5], "study": "k"});
    let retry = post_keyed(&app, "/observe", "obs-1", reordered).await;
    assert_eq!(retry, first);
    let (_, study) = app.get("/studies/k").await;
    assert_eq!(study["n_observations"], 1);

    let mut changed = body.clone();
    changed["y"] = json!(2.5);
    assert_error(
        &post_keyed(&app, "/observe", "obs-1", changed).await,
        StatusCode::CONFLICT,
        "idempotency_key_reused",
    );
    // Keys are scoped to the route.
    let trial = post_keyed(
        &app,
        "/trials",
        "obs-1",
        json!({"study": "k", "theta": [0.1, 0.1], "tau": 30}),
    )
    .await;
    assert_eq!(trial.0, StatusCode::CREATED, "{}", trial.1);
    // Without a key the import is a replicate.
    app.observe(body).await;
    let (_, study) = app.get("/studies/k").await;
    assert_eq!(study["n_observations"], 2);
    // A failed request keeps no answer: fixing the body under the same key works.
    let bad = post_keyed(
        &app,
        "/observe",
        "obs-2",
        json!({"study": "k", "theta": [5.0, 0.5], "tau": 10, "y": 1.0}),
    )
    .await;
    assert_eq!(bad.0, StatusCode::UNPROCESSABLE_ENTITY);
    let good = post_keyed(
        &app,
        "/observe",
        "obs-2",
        json!({"study": "k", "theta": [0.5, 0.5], "tau": 10, "y": 1.0}),
    )
    .await;
    assert_eq!(good.0, StatusCode::OK);
    assert_error(
        &post_keyed(
            &app,
            "/observe",
            "",
            json!({"study": "k", "theta": [0.5, 0.5], "tau": 10, "y": 1.0}),
        )
        .await,
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid_idempotency_key",
    );
}

#[tokio::test]
async fn a_retried_suggest_or_create_answers_the_first_answer() {
    let app = spawn_app().await;
    let spec = json!({
        "name": "k", "space": [{"name": "x", "low": 0.0, "high": 1.0}],
        "budgets": [1, 2], "goal": "maximize",
    });
    let created = post_keyed(&app, "/studies", "create", spec.clone()).await;
    assert_eq!(created.0, StatusCode::CREATED);
    assert_eq!(
        post_keyed(&app, "/studies", "create", spec.clone()).await,
        created
    );
    let plain = app.post("/studies", spec).await;
    assert_eq!(
        plain.0,
        StatusCode::OK,
        "an identical create without the key is 200"
    );

    let first = post_keyed(&app, "/suggest", "s-1", json!({"study": "k", "count": 2})).await;
    assert_eq!(first.0, StatusCode::OK);
    let retry = post_keyed(&app, "/suggest", "s-1", json!({"study": "k", "count": 2})).await;
    assert_eq!(retry, first);
    let (_, study) = app.get("/studies/k").await;
    assert_eq!(
        study["trials"]["pending"], 2,
        "the retry handed out nothing new"
    );
    let next = post_keyed(&app, "/suggest", "s-2", json!({"study": "k", "count": 2})).await;
    assert_ne!(next.1, first.1);
}

/// The sweep forgets a key once its 24 hours are over, and not a moment before: then the same
/// key with another body is a new request instead of a 409.
#[tokio::test]
async fn the_sweep_forgets_keys_after_24_hours() {
    let clock = Arc::new(ManualClock::starting_now());
    let app = spawn_with_clock(clock.clone()).await;
    app.create_study("k", json!({})).await;
    let body = |y: f64| json!({"study": "k", "theta": [0.5, 0.5], "tau": 10, "y": y});
    let first = post_keyed(&app, "/observe", "day-1", body(1.0)).await;
    assert_eq!(first.0, StatusCode::OK);

    clock.advance(Duration::from_secs(24 * 3600 - 60));
    assert_eq!(app.store.purge_idempotency().await.unwrap(), 0);
    let early = post_keyed(&app, "/observe", "day-1", body(2.0)).await;
    assert_error(&early, StatusCode::CONFLICT, "idempotency_key_reused");

    clock.advance(Duration::from_secs(120));
    assert_eq!(app.store.purge_idempotency().await.unwrap(), 1);
    let later = post_keyed(&app, "/observe", "day-1", body(2.0)).await;
    assert_eq!(later.0, StatusCode::OK, "{later:?}");
    assert_ne!(later.1["observations"], first.1["observations"]);
}
