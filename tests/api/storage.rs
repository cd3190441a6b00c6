use std::sync::Arc;
use std::time::Duration;

use besd::store::Store;
use besd::trial::{Clock, SystemClock};
use reqwest::StatusCode;
use serde_json::{json, Value};
use sqlx::migrate::Migrator;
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

/// A database written by a newer besd is refused with a clear error and left as it was.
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

/// A database at schema version 1 (0001 applied by sqlx itself, the history written with raw
/// SQL as that version's besd stored it) opens, migrates forward, keeps its history, and the
/// table the later migration adds is in use.
#[tokio::test]
async fn a_database_at_schema_version_1_migrates_forward() {
    // The stored spec is canonical JSON with every default filled in: take it from the server
    // rather than write it by hand.
    let scratch = spawn_app().await;
    scratch.create_study("s", json!({})).await;
    let spec: String = sqlx::query_scalar("SELECT spec FROM studies")
        .fetch_one(&mut connect(&scratch.dir).await)
        .await
        .unwrap();
    scratch.stop().await;

    let dir = Arc::new(TempDir::new().unwrap());
    let v1 = TempDir::new().unwrap();
    let initial = concat!(env!("CARGO_MANIFEST_DIR"), "/migrations/0001_initial.sql");
    std::fs::copy(initial, v1.path().join("0001_initial.sql")).unwrap();
    let url = format!("sqlite://{}?mode=rwc", db_path(&dir).display());
    let mut conn = SqliteConnection::connect(&url).await.unwrap();
    Migrator::new(v1.path())
        .await
        .unwrap()
        .run(&mut conn)
        .await
        .unwrap();
    let lease_expires_at = SystemClock.now_ms() + 3_600_000;
    let history = [
        "INSERT INTO studies (id, name, spec, n_observations, created_at)
         VALUES (1, 's', ?, 5, 1700000000000)",
        "INSERT INTO trials (id, study_id, theta, tau, state, phase, acquisition, tag, worker,
                             lease_seconds, lease_expires_at, created_at, updated_at)
         VALUES (1, 1, '[0.25,0.5]', 30, 'complete', 'user', NULL, NULL, 'w1', 600, NULL,
                 1700000000001, 1700000000002),
                (2, 1, '[0.75,-1.0]', 10, 'pending', 'user', NULL, NULL, 'w2', 600, ?,
                 1700000000003, 1700000000003)",
        "INSERT INTO observations (id, study_id, trial_id, seq, theta, tau, y, y_var, created_at)
         VALUES (1, 1, NULL, 1, '[0.1,1.5]', 10, 3.5, NULL, 1700000000010),
                (2, 1, NULL, 2, '[0.9,-1.5]', 100, 2.25, 0.01, 1700000000011),
                (3, 1, NULL, 3, '[0.5,0.0]', 30, 0.5, NULL, 1700000000012),
                (4, 1, 1, 4, '[0.25,0.5]', 30, 1.0, NULL, 1700000000013),
                (5, 1, NULL, 5, '[0.4,0.2]', 10, 0.75, NULL, 1700000000014)",
    ];
    sqlx::query(history[0])
        .bind(&spec)
        .execute(&mut conn)
        .await
        .unwrap();
    sqlx::query(history[1])
        .bind(lease_expires_at)
        .execute(&mut conn)
        .await
        .unwrap();
    sqlx::query(history[2]).execute(&mut conn).await.unwrap();
    conn.close().await.unwrap();
    assert_eq!(
        versions(&dir).await,
        vec![1],
        "the database starts at version 1"
    );

    let app = spawn_in(dir.clone(), None).await;
    let (status, study) = app.get("/studies/s").await;
    assert_eq!(status, StatusCode::OK, "{study}");
    assert_eq!(study["n_observations"], 5);
    let (_, listed) = app.get("/studies/s/observations").await;
    let ys: Vec<f64> = listed["observations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o["y"].as_f64().unwrap())
        .collect();
    assert_eq!(ys, vec![3.5, 2.25, 0.5, 1.0, 0.75]);
    let (_, trials) = app.get("/studies/s/trials").await;
    let states: Vec<&str> = trials["trials"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["state"].as_str().unwrap())
        .collect();
    assert_eq!(states, vec!["complete", "pending"]);

    let (status, recommended) = app.get("/recommendation?study=s").await;
    assert_eq!(status, StatusCode::OK, "{recommended}");
    assert_eq!(recommended["n"], 5);
    let dir = app.stop().await;
    assert_eq!(versions(&dir).await, vec![1, 2], "migrated to version 2");
    let recorded: Vec<(i64, String)> =
        sqlx::query_as("SELECT n, theta FROM recommendations WHERE study_id = 1")
            .fetch_all(&mut connect(&dir).await)
            .await
            .unwrap();
    let theta: Vec<f64> = serde_json::from_str(&recorded[0].1).unwrap();
    assert_eq!(recorded.len(), 1, "{recorded:?}");
    assert_eq!(recorded[0].0, 5);
    assert_eq!(json!(theta), recommended["theta"]);
}

async fn connect(dir: &TempDir) -> SqliteConnection {
    let url = format!("sqlite://{}", db_path(dir).display());
    SqliteConnection::connect(&url).await.unwrap()
}

async fn versions(dir: &TempDir) -> Vec<i64> {
    sqlx::query_scalar("SELECT version FROM _sqlx_migrations WHERE success ORDER BY version")
        .fetch_all(&mut connect(dir).await)
        .await
        .unwrap()
}
