use reqwest::{Method, StatusCode};
use serde_json::json;

use crate::helpers::{assert_error, spawn_app};

#[tokio::test]
async fn healthz_answers_ok() {
    let app = spawn_app().await;
    let (status, body) = app.get("/healthz").await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(body["status"], "ok");
}

#[tokio::test]
async fn unknown_route_and_wrong_method_are_json_errors() {
    let app = spawn_app().await;
    assert_error(
        &app.get("/nope").await,
        StatusCode::NOT_FOUND,
        "route_not_found",
    );
    let response = app.request(Method::PUT, "/studies").send().await.unwrap();
    assert_eq!(response.status(), StatusCode::METHOD_NOT_ALLOWED);
    let allow = response.headers()["allow"].to_str().unwrap().to_string();
    assert!(allow.contains("POST") && allow.contains("GET"), "{allow}");
    let body: serde_json::Value = response.json().await.unwrap();
    assert_eq!(body["error"]["code"], "method_not_allowed");
    assert_error(
        &app.send(app.request(Method::DELETE, "/suggest")).await,
        StatusCode::METHOD_NOT_ALLOWED,
        "method_not_allowed",
    );
}

#[tokio::test]
async fn committed_openapi_matches_the_code_and_the_served_copy() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_besd"))
        .arg("openapi")
        .output()
        .expect("besd openapi runs");
    assert!(out.status.success());
    let printed = String::from_utf8(out.stdout).unwrap();
    let committed = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi.yaml"))
        .expect("openapi.yaml is committed");
    assert!(
        printed == committed,
        "openapi.yaml is stale: run `cargo run -- openapi > openapi.yaml`"
    );
    let app = spawn_app().await;
    let served = app.get_text("/openapi.yaml").await;
    assert_eq!(served, committed);
    for path in [
        "/studies:",
        "/studies/{name}:",
        "/suggest:",
        "/observe:",
        "/trials:",
        "/trials/{id}/heartbeat:",
        "/trials/{id}/abandon:",
        "/trials/{id}/fail:",
        "/studies/{name}/trials:",
        "/studies/{name}/observations:",
        "/recommendation:",
        "/predict:",
        "/acquisition:",
        "/studies/{name}/model:",
        "/healthz:",
        "/metrics:",
        "/openapi.yaml:",
    ] {
        assert!(committed.contains(&format!("  {path}\n")), "{path} missing");
    }
}

#[tokio::test]
async fn metrics_count_requests_by_route_and_status() {
    let app = spawn_app().await;
    app.create_study("m", json!({})).await;
    app.get("/studies/nope").await;
    let text = app.get_text("/metrics").await;
    assert!(
        text.contains(r#"besd_http_requests_total{route="/studies",method="POST",status="201"} 1"#),
        "{text}"
    );
    assert!(text.contains(r#"route="/studies/{name}",method="GET",status="404""#));
    assert!(text.contains("besd_http_request_duration_seconds_bucket"));
    assert!(text.contains("besd_suggest_compute_seconds_count 0"));
    assert!(text.contains("besd_observations_stored 0"));
}

#[tokio::test]
async fn metrics_report_the_database_size_and_each_studys_rows() {
    let app = spawn_app().await;
    app.create_study("rows", json!({})).await;
    for y in [0.5, 0.25, 0.125] {
        app.observe(json!({"study": "rows", "theta": [0.5, 0.5], "tau": 100, "y": y}))
            .await;
    }
    let trial = app.suggest(json!({"study": "rows"})).await;
    assert_eq!(trial.len(), 1);
    let text = app.get_text("/metrics").await;
    let value = |line: &str| -> i64 {
        text.lines()
            .find_map(|l| l.strip_prefix(line)?.trim().parse().ok())
            .unwrap_or_else(|| panic!("no {line} in {text}"))
    };
    assert_eq!(
        value(r#"besd_study_rows{study="rows",table="observations"}"#),
        3
    );
    assert_eq!(value(r#"besd_study_rows{study="rows",table="trials"}"#), 1);
    assert_eq!(value("besd_observations_stored"), 3);
    // Whole pages of 4 KiB, at least one for each of the schema's tables and indexes.
    let bytes = value("besd_database_bytes");
    assert!(bytes % 4096 == 0 && bytes >= 10 * 4096, "{bytes}");
}

#[tokio::test]
async fn the_healthcheck_command_checks_a_live_server() {
    let app = spawn_app().await;
    let addr = app.base.trim_start_matches("http://").to_string();
    let check = |addr: String| {
        tokio::task::spawn_blocking(move || {
            std::process::Command::new(env!("CARGO_BIN_EXE_besd"))
                .args(["healthcheck", "--addr", &addr])
                .output()
                .expect("besd healthcheck runs")
        })
    };
    let up = check(addr).await.unwrap();
    assert!(up.status.success(), "{up:?}");
    assert_eq!(String::from_utf8_lossy(&up.stdout), "ok\n");
    app.stop().await;
    let free = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let closed = free.local_addr().unwrap().to_string();
    drop(free);
    let down = check(closed).await.unwrap();
    assert_eq!(down.status.code(), Some(1), "{down:?}");
}
