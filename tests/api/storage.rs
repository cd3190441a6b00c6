use std::sync::Arc;
use std::time::Duration;

use besd::store::Store;
use reqwest::StatusCode;
use serde_json::{json, Value};
use sqlx::{Connection, SqliteConnection};
use tempfile::TempDir;

use crate::helpers::{assert_error, db_path, spawn_app, spawn_in, spawn_on_store};

/// Another process holding the write lock is a storage fault: 503 with a clear error, nothing
/// half-stored, and the service recovers when the lock goes.
#[tokio::test]
async fn a_locked_database_is_503_and_the_service_recovers() {
    let dir = Arc::new(TempDir::new().unwrap());
    let store = Store::open_with_busy_timeout(&db_path(&dir), Duration::from_millis(50))
        .await
        .unwrap();
    let app = spawn_on_store(dir.clone(), store).await;
    app.create_study("s", json!({})).await;
    let import = json!({"study": "s", "theta": [0.5, 0.5], "tau": 10, "y": 1.0});
    app.observe(import.clone()).await;

    let url = format!("sqlite://{}", db_path(&dir).display());
    let mut intruder = SqliteConnection::connect(&url).await.unwrap();
    sqlx::query("BEGIN EXCLUSIVE")
        .execute(&mut intruder)
        .await
        .unwrap();
    let answer = app.post("/observe", import.clone()).await;
    assert_error(
        &answer,
        StatusCode::SERVICE_UNAVAILABLE,
        "storage_unavailable",
    );
    // Reads still work beside the lock (WAL).
    let (status, study) = app.get("/studies/s").await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(study["n_observations"], 1);

    sqlx::query("ROLLBACK")
        .execute(&mut intruder)
        .await
        .unwrap();
    let after = app.observe(import).await;
    assert_eq!(after["n"], 2);
}

/// Posts imports until one is refused; returns how many were stored and the refusal.
async fn fill(app: &crate::helpers::TestApp, at_most: usize) -> (usize, (StatusCode, Value)) {
    for stored in 0..at_most {
        let answer = app
            .post(
                "/observe",
                json!({"study": "s", "theta": [0.25, 0.75], "tau": 30, "y": stored as f64, "y_var": 0.5}),
            )
            .await;
        if answer.0 != StatusCode::OK {
            return (stored, answer);
        }
    }
    panic!("{at_most} imports and the database never filled up");
}

/// SQLite turning the database read-only under the writer: every write is 503 with a clear
/// error and stores nothing, reads go on, and writes resume on a connection without the fault.
#[tokio::test]
async fn a_read_only_database_is_503_and_the_service_recovers() {
    let app = spawn_app().await;
    app.create_study("s", json!({})).await;
    let import = json!({"study": "s", "theta": [0.5, 0.5], "tau": 10, "y": 1.0});
    app.observe(import.clone()).await;

    app.store.writer_pragma("query_only = ON").await.unwrap();
    for (path, body) in [
        ("/observe", import.clone()),
        ("/suggest", json!({"study": "s"})),
        (
            "/trials",
            json!({"study": "s", "theta": [0.5, 0.5], "tau": 30}),
        ),
    ] {
        let answer = app.post(path, body).await;
        assert_error(
            &answer,
            StatusCode::SERVICE_UNAVAILABLE,
            "storage_unavailable",
        );
        let message = answer.1["error"]["message"].as_str().unwrap();
        assert!(message.contains("readonly"), "{path}: {message}");
    }
    let answer = app
        .send(app.request(reqwest::Method::POST, "/studies").json(
            &json!({"name": "t", "space": [{"name": "x", "low": 0, "high": 1}],
                              "budgets": [1], "goal": "minimize"}),
        ))
        .await;
    assert_error(
        &answer,
        StatusCode::SERVICE_UNAVAILABLE,
        "storage_unavailable",
    );
    let (status, study) = app.get("/studies/s").await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(study["n_observations"], 1);
    assert_eq!(app.get("/studies/t").await.0, StatusCode::NOT_FOUND);
    let (_, trials) = app.get("/studies/s/trials").await;
    assert_eq!(trials["trials"], json!([]));

    // The fault lives in the writing connection, which cannot even begin a transaction now
    // (as with a file turned read-only), so the hook cannot lift it; a fresh connection on
    // the same file, after a graceful stop, writes again with the history intact.
    let dir = app.stop().await;
    let app = spawn_in(dir, None).await;
    assert_eq!(app.observe(import).await["n"], 2);
    assert_eq!(app.suggest(json!({"study": "s"})).await.len(), 1);
}

/// A full disk (the database may not grow by another page): 503 with a clear error, the
/// refused observation is not half-stored, and writing resumes once there is room.
#[tokio::test]
async fn a_full_disk_is_503_and_the_service_recovers() {
    let app = spawn_app().await;
    app.create_study("s", json!({})).await;
    // SQLite raises a limit below the current size to the current size: no page to spare.
    app.store.writer_pragma("max_page_count = 1").await.unwrap();
    let (stored, refused) = fill(&app, 5000).await;
    assert_error(
        &refused,
        StatusCode::SERVICE_UNAVAILABLE,
        "storage_unavailable",
    );
    let message = refused.1["error"]["message"].as_str().unwrap();
    assert!(message.contains("full"), "{message}");
    let (_, study) = app.get("/studies/s").await;
    assert_eq!(study["n_observations"], stored);
    let (_, listed) = app.get("/studies/s/observations").await;
    assert_eq!(listed["observations"].as_array().unwrap().len(), stored);

    app.store
        .writer_pragma("max_page_count = 1073741823")
        .await
        .unwrap();
    let answer = app
        .observe(json!({"study": "s", "theta": [0.5, 0.5], "tau": 10, "y": 1.0}))
        .await;
    assert_eq!(answer["n"], stored + 1);
}

/// Only one migration exists so far, so there is no older schema to migrate from; what can
/// go wrong today is a database written by a newer besd. It is refused with a clear error
/// and left as it was.
#[tokio::test]
async fn a_database_from_a_newer_schema_is_refused_unchanged() {
    let dir = Arc::new(TempDir::new().unwrap());
    let app = spawn_in(dir.clone(), None).await;
    app.create_study("s", json!({})).await;
    app.stop().await;
    let url = format!("sqlite://{}", db_path(&dir).display());
    let mut conn = SqliteConnection::connect(&url).await.unwrap();
    sqlx::query(
        "INSERT INTO _sqlx_migrations (version, description, success, checksum, execution_time)
         VALUES (9999, 'from the future', 1, x'00', 0)",
    )
    .execute(&mut conn)
    .await
    .unwrap();
    conn.close().await.unwrap();

    let refused = Store::open(&db_path(&dir)).await.err().expect("refused");
    assert!(refused.to_string().contains("9999"), "{refused}");
    let mut conn = SqliteConnection::connect(&url).await.unwrap();
    let studies: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM studies")
        .fetch_one(&mut conn)
        .await
        .unwrap();
    assert_eq!(studies, 1);
}
