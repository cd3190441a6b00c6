//! Crash safety: the real `besd serve` binary is SIGKILLed at random moments while several
//! clients post observations with Idempotency-Keys, and restarted on the same database file.
//! Every acknowledged observation must be stored exactly once, a retried key never stores a
//! second copy, and both studies keep suggesting afterwards.

use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, RwLock};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use reqwest::StatusCode;
use serde_json::{json, Value};
use tempfile::TempDir;

const CYCLES: usize = 12;
const WRITERS: usize = 6;
/// Trials the suggest/observe worker runs at most: keeps the model small in the dev profile.
const MODEL_TRIALS: usize = 30;

/// Starts the server on a free loopback port and returns it with its base URL, read from its
/// "besd is serving" log line. A thread keeps draining its stderr so logging never blocks.
fn start(db: &Path) -> (Child, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_besd"))
        .args([
            "serve",
            "--addr",
            "127.0.0.1:0",
            "--log-format",
            "json",
            "--db",
        ])
        .arg(db)
        .env("RUST_LOG", "info,sqlx=warn")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("besd starts");
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let Ok(log) = serde_json::from_str::<Value>(&line) else {
                continue;
            };
            if let Some(addr) = log["fields"]["addr"].as_str() {
                let _ = tx.send(format!("http://{addr}"));
            }
        }
    });
    let base = rx
        .recv_timeout(Duration::from_secs(20))
        .expect("the server says where it listens");
    (child, base)
}

/// A POST retried with the same Idempotency-Key until the server answers it, across kills
/// and restarts; a retry counts in `retries`. Any answer but 200 fails the test.
async fn post_until_answered(
    client: &reqwest::Client,
    base: &RwLock<String>,
    path: &str,
    key: &str,
    body: &Value,
    retries: &AtomicUsize,
) -> Value {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let url = format!("{}{path}", base.read().unwrap());
        let sent = client
            .post(url)
            .header("idempotency-key", key)
            .json(body)
            .send()
            .await;
        match sent {
            Ok(response) => {
                let status = response.status();
                // The body can be cut off by a kill too: then retry.
                if let Ok(text) = response.text().await {
                    assert_eq!(status, StatusCode::OK, "{path} {key}: {text}");
                    return serde_json::from_str(&text).unwrap();
                }
            }
            Err(_) => assert!(
                Instant::now() < deadline,
                "{path} {key}: no answer for 60 s"
            ),
        }
        retries.fetch_add(1, Ordering::Relaxed);
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

async fn create(client: &reqwest::Client, base: &str, name: &str, strategy: &str) {
    let spec = json!({
        "name": name,
        "space": [{"name": "a", "low": 0.0, "high": 1.0}, {"name": "b", "low": 0.0, "high": 1.0}],
        "budgets": [10, 100],
        "goal": "minimize",
        "strategy": strategy,
        "initial_design": 4,
    });
    let response = client
        .post(format!("{base}/studies"))
        .json(&spec)
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), StatusCode::CREATED);
}

async fn get_json(client: &reqwest::Client, url: &str) -> Value {
    let response = client.get(url).send().await.unwrap();
    response.json().await.unwrap()
}

async fn all_observations(client: &reqwest::Client, base: &str, study: &str) -> Vec<Value> {
    let mut all = Vec::new();
    loop {
        let after = all.last().map_or(0, |o: &Value| o["id"].as_i64().unwrap());
        let page = get_json(
            client,
            &format!("{base}/studies/{study}/observations?after={after}&limit=1000"),
        )
        .await;
        let rows = page["observations"].as_array().unwrap().clone();
        if rows.is_empty() {
            return all;
        }
        all.extend(rows);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn acknowledged_observations_survive_sigkill_exactly_once() {
    let dir = TempDir::new().unwrap();
    let db = dir.path().join("besd.db");
    let client = reqwest::Client::builder()
        .timeout(Duration::from_secs(5))
        .build()
        .unwrap();
    let (mut server, base) = start(&db);
    // Imports hammer a study whose suggestions cost nothing at any n; trials go to a modelled one.
    create(&client, &base, "crash", "random").await;
    create(&client, &base, "model", "besd").await;
    let base = Arc::new(RwLock::new(base));
    let stop = Arc::new(AtomicBool::new(false));
    let retries = Arc::new(AtomicUsize::new(0));

    // Each writer imports observations whose y names the key (writer, seq), so a duplicate
    // shows as a repeated y. It returns the observation id each acknowledged key was given.
    let mut writers = Vec::new();
    for w in 0..WRITERS {
        let (client, base, stop, retries) =
            (client.clone(), base.clone(), stop.clone(), retries.clone());
        writers.push(tokio::spawn(async move {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(w as u64);
            let mut acked = HashMap::new();
            for seq in 0.. {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                let y = (w * 1_000_000 + seq) as f64;
                let body = json!({"study": "crash", "theta": [rng.random::<f64>(), rng.random::<f64>()],
                                  "tau": 10, "y": y});
                let key = format!("import-{w}-{seq}");
                let answer =
                    post_until_answered(&client, &base, "/observe", &key, &body, &retries).await;
                acked.insert(y as i64, answer["observations"][0].as_i64().unwrap());
            }
            acked
        }));
    }
    // One worker runs the suggest/observe loop by trial, with keys on both calls.
    let trials = {
        let (client, base, stop, retries) =
            (client.clone(), base.clone(), stop.clone(), retries.clone());
        tokio::spawn(async move {
            let mut done = Vec::new();
            for i in 0..MODEL_TRIALS {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                let body = json!({"study": "model", "worker": "m"});
                let key = format!("suggest-{i}");
                let answer =
                    post_until_answered(&client, &base, "/suggest", &key, &body, &retries).await;
                let trial = &answer["trials"][0];
                let theta: Vec<f64> = serde_json::from_value(trial["theta"].clone()).unwrap();
                let y = (theta[0] - 0.3).powi(2) + (theta[1] - 0.6).powi(2);
                let id = trial["trial"].as_i64().unwrap();
                let body = json!({"study": "model", "trial": id, "y": y});
                let key = format!("observe-{i}");
                post_until_answered(&client, &base, "/observe", &key, &body, &retries).await;
                done.push(id);
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
            done
        })
    };

    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    let mut kills = 0;
    for _ in 0..CYCLES {
        tokio::time::sleep(Duration::from_millis(rng.random_range(150..700))).await;
        server.kill().unwrap(); // SIGKILL: no shutdown, no checkpoint
        server.wait().unwrap();
        kills += 1;
        let (restarted, url) = start(&db);
        server = restarted;
        *base.write().unwrap() = url;
    }
    stop.store(true, Ordering::Relaxed);
    let mut acked = HashMap::new();
    for writer in writers {
        acked.extend(writer.await.unwrap());
    }
    let done = trials.await.unwrap();
    let base = base.read().unwrap().clone();

    let stored = all_observations(&client, &base, "crash").await;
    let mut copies: HashMap<i64, Vec<i64>> = HashMap::new();
    for o in &stored {
        let y = o["y"].as_f64().unwrap() as i64;
        copies.entry(y).or_default().push(o["id"].as_i64().unwrap());
    }
    let lost = acked.keys().filter(|y| !copies.contains_key(y)).count();
    let duplicated = copies.values().filter(|ids| ids.len() > 1).count();
    println!(
        "crash: {kills} kills survived, {} observations acknowledged, {} stored, {lost} lost, \
         {duplicated} duplicated, {} retries, {} trials completed",
        acked.len(),
        stored.len(),
        retries.load(Ordering::Relaxed),
        done.len()
    );
    assert_eq!(lost, 0, "acknowledged observations were lost");
    assert_eq!(duplicated, 0, "a retried key stored a second copy");
    for (y, id) in &acked {
        assert_eq!(
            &copies[y],
            &vec![*id],
            "y = {y} is not the acknowledged row"
        );
    }
    // Anything stored but not acknowledged was in flight at a kill, and its retry found it.
    assert_eq!(stored.len(), acked.len());
    assert!(acked.len() > 100 && retries.load(Ordering::Relaxed) > 0);

    // Every completed trial is there once, and both studies go on suggesting.
    let by_trial = all_observations(&client, &base, "model").await;
    let mut trial_ids: Vec<i64> = by_trial
        .iter()
        .map(|o| o["trial"].as_i64().unwrap())
        .collect();
    trial_ids.sort();
    let mut expected = done.clone();
    expected.sort();
    assert_eq!(trial_ids, expected);
    for study in ["crash", "model"] {
        let response = client
            .post(format!("{base}/suggest"))
            .json(&json!({"study": study, "count": 2}))
            .send()
            .await
            .unwrap();
        assert_eq!(response.status(), StatusCode::OK, "{study}");
        let answer: Value = response.json().await.unwrap();
        assert_eq!(answer["trials"].as_array().unwrap().len(), 2, "{answer}");
    }
    server.kill().unwrap();
    server.wait().unwrap();
}

/// `POST /admin/backup` while several clients keep posting: the copy is consistent (a prefix of the
/// history, every value as acknowledged), holds every observation acknowledged before the backup
/// began, and a server started on a copy (then one `besd backup` took) answers the
/// recommendation the original does.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_backup_under_load_holds_every_acknowledged_observation() {
    const POSTS: usize = 80;
    let dir = TempDir::new().unwrap();
    let live = dir.path().join("live.db");
    let (mut server, base) = start(&live);
    let client = reqwest::Client::new();
    create(&client, &base, "live", "besd").await;

    let acked: Arc<RwLock<Vec<(i64, f64)>>> = Arc::default();
    let writers: Vec<_> = (0..WRITERS as u64)
        .map(|w| {
            let (client, base, acked) = (client.clone(), base.clone(), acked.clone());
            tokio::spawn(async move {
                let mut rng = Xoshiro256PlusPlus::seed_from_u64(w);
                for _ in 0..POSTS {
                    let (a, b): (f64, f64) = (rng.random(), rng.random());
                    let tau = if rng.random::<bool>() { 10 } else { 100 };
                    let body = json!({"study": "live", "theta": [a, b], "tau": tau, "y": a + b});
                    let answer: Value = client
                        .post(format!("{base}/observe"))
                        .json(&body)
                        .send()
                        .await
                        .unwrap()
                        .json()
                        .await
                        .unwrap();
                    let id = answer["observations"][0].as_i64().expect("acknowledged");
                    acked.write().unwrap().push((id, a + b));
                }
            })
        })
        .collect();
    while acked.read().unwrap().len() < WRITERS * POSTS / 3 {
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let before: Vec<(i64, f64)> = acked.read().unwrap().clone();
    let backup = |out: &Path| {
        let out_put = Command::new(env!("CARGO_BIN_EXE_besd"))
            .args(["backup", "--db"])
            .arg(&live)
            .arg("--out")
            .arg(out)
            .output()
            .unwrap();
        assert!(out_put.status.success(), "{out_put:?}");
        String::from_utf8(out_put.stdout).unwrap()
    };
    // Under load through the server (`POST /admin/backup`), once quiet through the command:
    // the two run the same code.
    let said: Value = client
        .post(format!("{base}/admin/backup"))
        .json(&json!({"name": "under-load.db"}))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let snap = dir.path().join("under-load.db");
    assert_eq!(said["path"], snap.display().to_string(), "{said}");
    assert_eq!(said["integrity"], "ok", "{said}");
    let still_writing = acked.read().unwrap().len() < WRITERS * POSTS;
    for w in writers {
        w.await.unwrap();
    }

    let (mut copy, copy_base) = start(&snap);
    let stored = all_observations(&client, &copy_base, "live").await;
    let ids: Vec<i64> = stored.iter().map(|o| o["id"].as_i64().unwrap()).collect();
    assert_eq!(
        ids,
        (1..=ids.len() as i64).collect::<Vec<_>>(),
        "a prefix of the history"
    );
    assert_eq!(
        said["observations"].as_u64(),
        Some(ids.len() as u64),
        "{said}"
    );
    let y_of: HashMap<i64, f64> = stored
        .iter()
        .map(|o| (o["id"].as_i64().unwrap(), o["y"].as_f64().unwrap()))
        .collect();
    for (id, y) in &before {
        assert_eq!(
            y_of.get(id),
            Some(y),
            "acknowledged observation {id} in the copy"
        );
    }
    for (id, y) in acked.read().unwrap().iter() {
        if let Some(stored) = y_of.get(id) {
            assert_eq!(stored, y, "observation {id} as acknowledged");
        }
    }
    copy.kill().unwrap();
    eprintln!(
        "backup: {} of {} observations in the copy taken under load ({} acknowledged before it; \
         writers still running during it: {still_writing})",
        ids.len(),
        WRITERS * POSTS,
        before.len()
    );

    // Once the writers are done, a copy answers exactly as the original.
    let quiet = dir.path().join("quiet.db");
    tokio::task::block_in_place(|| backup(&quiet));
    let original = get_json(&client, &format!("{base}/recommendation?study=live")).await;
    let (mut restored, restored_base) = start(&quiet);
    let again = get_json(
        &client,
        &format!("{restored_base}/recommendation?study=live"),
    )
    .await;
    assert_eq!(original["n"].as_u64(), Some((WRITERS * POSTS) as u64));
    assert_eq!(original, again);
    restored.kill().unwrap();
    server.kill().unwrap();
}
