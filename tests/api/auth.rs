use reqwest::{Method, StatusCode};
use serde_json::json;

use crate::helpers::{assert_error, spawn_app, spawn_with_token};

#[tokio::test]
async fn with_a_token_every_route_but_healthz_needs_it() {
    let app = spawn_with_token("s3cret").await;
    let anonymous = reqwest::Client::new();
    let url = |p: &str| format!("{}{p}", app.base);

    let healthz = anonymous.get(url("/healthz")).send().await.unwrap();
    assert_eq!(healthz.status(), StatusCode::OK);

    for (method, path) in [
        (Method::GET, "/studies"),
        (Method::POST, "/suggest"),
        (Method::GET, "/metrics"),
        (Method::GET, "/openapi.yaml"),
        (Method::GET, "/no-such-route"),
    ] {
        let response = anonymous
            .request(method.clone(), url(path))
            .send()
            .await
            .unwrap();
        assert_eq!(
            response.status(),
            StatusCode::UNAUTHORIZED,
            "{method} {path}"
        );
        assert_eq!(response.headers()["www-authenticate"], "Bearer");
        let body: serde_json::Value = response.json().await.unwrap();
        assert_eq!(body["error"]["code"], "unauthorized");
    }
    let wrong = app
        .send(anonymous.get(url("/studies")).bearer_auth("s3cret-not"))
        .await;
    assert_error(&wrong, StatusCode::UNAUTHORIZED, "unauthorized");
    let basic = app
        .send(
            anonymous
                .get(url("/studies"))
                .header("authorization", "Basic czNjcmV0"),
        )
        .await;
    assert_error(&basic, StatusCode::UNAUTHORIZED, "unauthorized");

    // The scheme is case-insensitive (RFC 9110), the token is not.
    for (header, status) in [
        ("bearer s3cret", StatusCode::OK),
        ("BEARER s3cret", StatusCode::OK),
        ("Bearer S3CRET", StatusCode::UNAUTHORIZED),
        ("Bearer  s3cret", StatusCode::UNAUTHORIZED),
        ("Bearers3cret", StatusCode::UNAUTHORIZED),
    ] {
        let answer = app
            .send(
                anonymous
                    .get(url("/studies"))
                    .header("authorization", header),
            )
            .await;
        assert_eq!(answer.0, status, "{header}: {}", answer.1);
    }

    // The helper's client sends the right token.
    app.create_study("a", json!({})).await;
    let (status, body) = app.get("/studies").await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(body["studies"][0]["name"], "a");
}

#[tokio::test]
async fn without_a_token_no_auth_is_needed() {
    let app = spawn_app().await;
    let (status, _) = app.get("/studies").await;
    assert_eq!(status, StatusCode::OK);
}
