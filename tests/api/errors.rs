use reqwest::{Method, StatusCode};
use serde_json::json;

use crate::helpers::{assert_error, spawn_app};

#[tokio::test]
async fn malformed_unsupported_and_oversized_bodies() {
    let app = spawn_app().await;
    app.create_study("e", json!({})).await;
    let raw = |body: &'static str| {
        app.request(Method::POST, "/observe")
            .header("content-type", "application/json")
            .body(body)
    };
    for body in [
        "{",
        "not json",
        r#"{"study": "e", "theta": [NaN, 0], "tau": 10, "y": 1}"#,
        r#"{"study": "e", "theta": [0.5, 0], "tau": 10, "y": Infinity}"#,
        r#"{"study": "e", "theta": [0.5, 0], "tau": 10, "y": -Infinity}"#,
        r#"{"study": "e", "theta": [0.5, 0], "tau": 10, "y": 1e999}"#,
        "",
    ] {
        assert_error(
            &app.send(raw(body)).await,
            StatusCode::BAD_REQUEST,
            "malformed_json",
        );
    }
    let deep = format!("{}{}", "[".repeat(10_000), "]".repeat(10_000));
    let answer = app
        .send(
            app.request(Method::POST, "/suggest")
                .header("content-type", "application/json")
                .body(deep),
        )
        .await;
    assert_error(&answer, StatusCode::BAD_REQUEST, "malformed_json");

    let text = app
        .send(
            app.request(Method::POST, "/suggest")
                .body(r#"{"study": "e"}"#),
        )
        .await;
    assert_error(
        &text,
        StatusCode::UNSUPPORTED_MEDIA_TYPE,
        "unsupported_media_type",
    );
    let plain = app
        .send(
            app.request(Method::POST, "/suggest")
                .header("content-type", "text/plain")
                .body(r#"{"study": "e"}"#),
        )
        .await;
    assert_error(
        &plain,
        StatusCode::UNSUPPORTED_MEDIA_TYPE,
        "unsupported_media_type",
    );

    let huge = format!(r#"{{"study": "e", "worker": "{}"}}"#, "w".repeat(1 << 20));
    let answer = app
        .send(
            app.request(Method::POST, "/suggest")
                .header("content-type", "application/json")
                .body(huge),
        )
        .await;
    assert_error(&answer, StatusCode::PAYLOAD_TOO_LARGE, "payload_too_large");
    // Just under the limit is fine as far as the size goes.
    let padded = format!(
        r#"{{"study": "e", "worker": "w"{}}}"#,
        " ".repeat((1 << 20) - 40)
    );
    let (status, _) = app
        .send(
            app.request(Method::POST, "/suggest")
                .header("content-type", "application/json; charset=utf-8")
                .body(padded),
        )
        .await;
    assert_eq!(status, StatusCode::OK);
}

#[tokio::test]
async fn invalid_requests_are_422_and_change_nothing() {
    let app = spawn_app().await;
    app.create_study("e", json!({})).await;
    let trial = app.suggest(json!({"study": "e"})).await[0]["trial"].clone();
    let theta = json!([0.5, 0.0]);
    for (path, body, code) in [
        (
            "/observe",
            json!({"study": "e", "theta": [0.5], "tau": 10, "y": 1}),
            "invalid_theta",
        ),
        (
            "/observe",
            json!({"study": "e", "theta": [0.5, 0.0, 1.0], "tau": 10, "y": 1}),
            "invalid_theta",
        ),
        (
            "/observe",
            json!({"study": "e", "theta": [1.5, 0.0], "tau": 10, "y": 1}),
            "invalid_theta",
        ),
        (
            "/observe",
            json!({"study": "e", "theta": theta, "tau": 11, "y": 1}),
            "invalid_tau",
        ),
        (
            "/observe",
            json!({"study": "e", "theta": theta, "tau": 10, "y": 1, "y_var": -0.1}),
            "invalid_y_var",
        ),
        (
            "/observe",
            json!({"study": "e", "theta": theta, "tau": 10, "y": 2e12}),
            "invalid_y",
        ),
        (
            "/observe",
            json!({"study": "e", "theta": theta, "tau": 10, "y": "1.0"}),
            "invalid_request",
        ),
        (
            "/observe",
            json!({"study": "e", "theta": theta, "tau": 10, "y_variance": 1.0, "y": 1}),
            "invalid_request",
        ),
        (
            "/observe",
            json!({"study": "e", "theta": theta, "y": 1}),
            "invalid_request",
        ),
        (
            "/observe",
            json!({"study": "e", "trial": trial, "y": 1, "results": []}),
            "invalid_request",
        ),
        (
            "/observe",
            json!({"study": "e", "trial": trial, "results": []}),
            "invalid_request",
        ),
        (
            "/observe",
            json!({"study": "e", "trial": trial, "results": [{"tau": 10, "y": 1}, {"tau": 10, "y": 1}]}),
            "duplicate_tau",
        ),
        (
            "/observe",
            json!({"study": "e", "trial": "one", "y": 1}),
            "invalid_request",
        ),
        (
            "/observe",
            json!({"study": "bad name", "trial": trial, "y": 1}),
            "invalid_name",
        ),
        (
            "/suggest",
            json!({"study": "e", "count": 0}),
            "invalid_count",
        ),
        (
            "/suggest",
            json!({"study": "e", "count": 101}),
            "invalid_count",
        ),
        (
            "/suggest",
            json!({"study": "e", "count": -1}),
            "invalid_request",
        ),
        (
            "/suggest",
            json!({"study": "e", "count": 1.5}),
            "invalid_request",
        ),
        (
            "/suggest",
            json!({"study": "e", "lease_seconds": 0}),
            "invalid_lease",
        ),
        (
            "/suggest",
            json!({"study": "e", "worker": ""}),
            "invalid_worker",
        ),
        (
            "/suggest",
            json!({"study": "e", "workers": "w"}),
            "invalid_request",
        ),
        ("/suggest", json!({}), "invalid_request"),
        ("/suggest", json!([1, 2]), "invalid_request"),
        (
            "/trials",
            json!({"study": "e", "theta": [0.5, 9.0], "tau": 10}),
            "invalid_theta",
        ),
        (
            "/trials",
            json!({"study": "e", "theta": [0.5, 0.0], "tau": 0}),
            "invalid_tau",
        ),
        (
            "/predict",
            json!({"study": "e", "points": []}),
            "invalid_points",
        ),
        (
            "/predict",
            json!({"study": "e", "points": [{"theta": [0.5], "tau": 10}]}),
            "invalid_theta",
        ),
    ] {
        let answer = app.post(path, body.clone()).await;
        assert_error(&answer, StatusCode::UNPROCESSABLE_ENTITY, code);
    }
    let (_, study) = app.get("/studies/e").await;
    assert_eq!(study["n_observations"], 0);
    assert_eq!(study["trials"]["pending"], 1);
    assert_eq!(study["trials"]["queued"], 0);
}

#[tokio::test]
async fn unknown_studies_and_trials_are_404() {
    let app = spawn_app().await;
    app.create_study("e", json!({})).await;
    let other = app.create_study("f", json!({})).await;
    assert_eq!(other["name"], "f");
    let f_trial = app.suggest(json!({"study": "f"})).await[0]["trial"].clone();
    for (path, body, code) in [
        ("/suggest", json!({"study": "nope"}), "study_not_found"),
        (
            "/observe",
            json!({"study": "nope", "trial": 1, "y": 1}),
            "study_not_found",
        ),
        (
            "/observe",
            json!({"study": "e", "trial": 999, "y": 1}),
            "trial_not_found",
        ),
        (
            "/observe",
            json!({"study": "e", "trial": f_trial, "y": 1}),
            "trial_not_found",
        ),
        ("/trials/999/heartbeat", json!({}), "trial_not_found"),
        ("/trials/abc/abandon", json!({}), "not_found"),
        (
            "/trials/999/fail",
            json!({"reason": "x"}),
            "trial_not_found",
        ),
    ] {
        assert_error(&app.post(path, body).await, StatusCode::NOT_FOUND, code);
    }
    for path in [
        "/studies/nope",
        "/studies/nope/trials",
        "/studies/nope/observations",
        "/studies/nope/model",
        "/studies/.../model",
        "/recommendation?study=nope",
    ] {
        assert_error(
            &app.get(path).await,
            StatusCode::NOT_FOUND,
            "study_not_found",
        );
    }
}

#[tokio::test]
async fn bad_queries_are_422_and_the_model_needs_data() {
    let app = spawn_app().await;
    app.create_study("e", json!({})).await;
    for path in [
        "/studies/e/trials?limit=abc",
        "/studies/e/trials?state=sleeping",
        "/studies/e/trials?limit=0",
        "/studies/e/observations?format=xml",
        "/studies/e/observations?colour=red",
        "/recommendation",
    ] {
        assert_error(
            &app.get(path).await,
            StatusCode::UNPROCESSABLE_ENTITY,
            "invalid_query",
        );
    }
    for path in ["/recommendation?study=e", "/studies/e/model"] {
        assert_error(
            &app.get(path).await,
            StatusCode::CONFLICT,
            "model_not_ready",
        );
    }
    let predict = app
        .post(
            "/predict",
            json!({"study": "e", "points": [{"theta": [0.5, 0.0], "tau": 10}]}),
        )
        .await;
    assert_error(&predict, StatusCode::CONFLICT, "model_not_ready");
}

/// Found by attacking a running server: boxes whose squared widths overflow or underflow
/// made every model request panic in the Cholesky factorisation (500), and extreme costs
/// turned `cumulative_cost` and `gis_per_cost` into JSON nulls. Such specs are now refused,
/// and a study at the accepted limits answers every model request with finite numbers.
#[tokio::test]
async fn specs_whose_arithmetic_overflows_are_refused_and_the_limits_work() {
    let app = spawn_app().await;
    let one = |low: f64, high: f64| json!([{"name": "a", "low": low, "high": high}]);
    for extra in [
        json!({"space": one(-1e308, 1e308)}),
        json!({"space": one(1e300, 1.5e300)}),
        json!({"space": one(0.0, 5e-324)}),
        json!({"space": one(-5e-324, 0.0)}),
        json!({"costs": [1e-300, 1.0, 1.0]}),
        json!({"costs": [1.0, 1.0, 1e308]}),
        json!({"space": (0..1001).map(|i| json!({"name": format!("p{i}"), "low": 0, "high": 1})).collect::<Vec<_>>()}),
    ] {
        let mut spec = json!({"name": "bad", "budgets": [10, 30, 100], "goal": "minimize",
            "space": one(0.0, 1.0)});
        for (k, v) in extra.as_object().unwrap() {
            spec[k] = v.clone();
        }
        let answer = app.post("/studies", spec).await;
        assert_error(&answer, StatusCode::UNPROCESSABLE_ENTITY, "invalid_spec");
    }

    let limits = [
        ("wide", one(-1e100, 1e100), json!([1e-12, 1.0, 1e20])),
        ("narrow", one(1.0, 1.0 + 1e-15), json!([1e20, 1e20, 1e20])),
        ("tiny", one(0.0, 1e-100), json!([1e-12, 1e-12, 1e-12])),
    ];
    for (name, space, costs) in limits {
        app.create_study(
            name,
            json!({"space": space, "costs": costs, "initial_design": 2}),
        )
        .await;
        let (low, high) = (space[0]["low"].clone(), space[0]["high"].clone());
        for (i, (theta, tau)) in [(&low, 10), (&high, 30), (&low, 100), (&high, 100)]
            .into_iter()
            .enumerate()
        {
            app.observe(json!({"study": name, "theta": [theta], "tau": tau, "y": i as f64}))
                .await;
        }
        let point = json!([{"theta": [low], "tau": 10}, {"theta": [high], "tau": 100}]);
        let answers = [
            app.post("/suggest", json!({"study": name, "count": 2}))
                .await,
            app.get(&format!("/recommendation?study={name}")).await,
            app.post("/predict", json!({"study": name, "points": point}))
                .await,
            app.post("/acquisition", json!({"study": name, "points": point}))
                .await,
            app.get(&format!("/studies/{name}/model")).await,
            app.get(&format!("/studies/{name}")).await,
        ];
        for (status, body) in answers {
            assert_eq!(status, StatusCode::OK, "{name}: {body}");
            assert!(
                no_nulls_but(&body, &["task", "fitted_at", "worker", "reason"]),
                "{name}: {body}"
            );
        }
    }
}

/// Non-finite floats serialise as null; the named keys may be null by the schema.
fn no_nulls_but(value: &serde_json::Value, nullable: &[&str]) -> bool {
    match value {
        serde_json::Value::Null => false,
        serde_json::Value::Array(items) => items.iter().all(|v| no_nulls_but(v, nullable)),
        serde_json::Value::Object(map) => map.iter().all(|(k, v)| {
            (v.is_null() && nullable.contains(&k.as_str())) || no_nulls_but(v, nullable)
        }),
        _ => true,
    }
}

/// A JSON object with a repeated key means different things to different parsers (the
/// first or the last wins); it is refused rather than silently read one way.
#[tokio::test]
async fn duplicate_keys_are_refused() {
    let app = spawn_app().await;
    app.create_study("e", json!({})).await;
    app.create_study("f", json!({})).await;
    for body in [
        r#"{"study": "e", "theta": [0.5, 0], "tau": 10, "y": 1, "y": 2}"#,
        r#"{"study": "e", "study": "f", "theta": [0.5, 0], "tau": 10, "y": 1}"#,
        r#"{"study": "e", "trial": 1, "results": [{"tau": 10, "tau": 30, "y": 1}]}"#,
    ] {
        let answer = app
            .send(
                app.request(Method::POST, "/observe")
                    .header("content-type", "application/json")
                    .body(body),
            )
            .await;
        assert_error(&answer, StatusCode::UNPROCESSABLE_ENTITY, "invalid_request");
        assert!(answer.1["error"]["message"]
            .as_str()
            .unwrap()
            .contains("duplicate field"));
    }
    for name in ["e", "f"] {
        assert_eq!(
            app.get(&format!("/studies/{name}")).await.1["n_observations"],
            0
        );
    }
}

/// The schema of POST /trials/{id}/fail allows a `null` body, so the server does too.
#[tokio::test]
async fn fail_accepts_a_null_body() {
    let app = spawn_app().await;
    app.create_study("e", json!({})).await;
    let trial = app.suggest(json!({"study": "e"})).await[0]["trial"].clone();
    let answer = app
        .send(
            app.request(Method::POST, &format!("/trials/{trial}/fail"))
                .header("content-type", "application/json; charset=utf-8")
                .body("null"),
        )
        .await;
    assert_eq!(answer.0, StatusCode::OK, "{}", answer.1);
    assert_eq!(answer.1["state"], "failed");
    assert_eq!(answer.1["reason"], serde_json::Value::Null);
}
