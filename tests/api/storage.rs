use std::sync::Arc;
use std::time::Duration;

use besd::store::Store;
use reqwest::StatusCode;
use serde_json::json;
use sqlx::{Connection, SqliteConnection};
use tempfile::TempDir;

use crate::helpers::{assert_error, db_path, spawn_on_store};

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
