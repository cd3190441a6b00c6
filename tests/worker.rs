//! `besd worker` against the real server (in process, port 0, a temporary database): it
//! creates the study, posts exactly what its simulations produced at every budget a run
//! passes, shares a study with another worker, waits out a server that is not up yet, stops
//! at a cost, and gives its live trial back when told to stop.

use std::time::Duration;

use besd::rl::Task;
use besd::server::{self, App};
use besd::store::Store;
use besd::worker::{self, Client, RetryPolicy, WorkerConfig};
use serde_json::Value;

const TOKEN: &str = "s3cret";

struct Spawned {
    url: String,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    done: tokio::task::JoinHandle<()>,
    _dir: tempfile::TempDir,
}

impl Spawned {
    async fn stop(mut self) {
        let _ = self.stop.take().unwrap().send(());
        self.done.await.unwrap();
    }
}

async fn spawn_on(listener: tokio::net::TcpListener, dir: tempfile::TempDir) -> Spawned {
    let url = format!("http://{}", listener.local_addr().unwrap());
    let store = Store::open(&dir.path().join("besd.db")).await.unwrap();
    let app = App::new(store, Some(TOKEN));
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let done = tokio::spawn(async move {
        server::run(listener, app, async {
            let _ = rx.await;
        })
        .await
        .unwrap()
    });
    Spawned {
        url,
        stop: Some(tx),
        done,
        _dir: dir,
    }
}

async fn spawn_server() -> Spawned {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    spawn_on(listener, tempfile::tempdir().unwrap()).await
}

fn client(url: &str) -> Client {
    let retry = RetryPolicy {
        attempts: 30,
        base: Duration::from_millis(20),
        max: Duration::from_millis(200),
    };
    Client::new(url, Some(TOKEN.into()), retry).unwrap()
}

fn config(study: &str, task: Task) -> WorkerConfig {
    WorkerConfig {
        study: study.into(),
        task,
        worker: format!("{study}-w"),
        max_trials: None,
        max_cost: None,
        seed: 42,
    }
}

fn never() -> std::future::Pending<()> {
    std::future::pending()
}

async fn observations(c: &Client, study: &str) -> Vec<Value> {
    c.get(&format!("/studies/{study}/observations"))
        .await
        .unwrap()["observations"]
        .as_array()
        .unwrap()
        .clone()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn creates_the_study_and_posts_its_simulations_at_every_budget() {
    let s = spawn_server().await;
    let c = client(&s.url);
    let cfg = WorkerConfig {
        max_trials: Some(3),
        ..config("gw10-a", Task::Gw10)
    };
    let summary = worker::run(&c, &cfg, never()).await.unwrap();
    assert_eq!(summary.completed, 3);
    assert!(!summary.interrupted);

    let study = c.get("/studies/gw10-a").await.unwrap();
    assert_eq!(study["task"], "gw10");
    assert_eq!(study["checkpoints"], true);
    assert_eq!(study["budgets"], serde_json::json!([200, 600, 1000]));
    assert_eq!(study["trials"]["complete"], 3);
    // Three initial-design runs to τ_max: each costs τ_max once.
    assert_eq!(study["cumulative_cost"], 3000.0);

    let obs = observations(&c, "gw10-a").await;
    assert_eq!(obs.len(), 9);
    for trial in obs.chunks(3) {
        let id = trial[0]["trial"].as_i64().unwrap();
        let theta: Vec<f64> = trial[0]["theta"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        // Recompute the trial independently of the worker loop: same seed, same numbers.
        let want = besd::rl::simulate_trial(
            Task::Gw10,
            &theta,
            &[200, 600, 1000],
            worker::trial_seed(42, id),
        )
        .unwrap();
        for (o, w) in trial.iter().zip(&want) {
            assert_eq!(o["trial"].as_i64(), Some(id));
            assert_eq!(o["tau"].as_u64(), Some(w.tau));
            assert_eq!(o["y"].as_f64(), Some(w.y));
            assert_eq!(o["y_var"].as_f64(), Some(w.y_var));
        }
    }
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_workers_share_a_study_and_stop_at_the_cost() {
    let s = spawn_server().await;
    let c = client(&s.url);
    let a = WorkerConfig {
        max_cost: Some(4000.0),
        worker: "a".into(),
        ..config("shared", Task::Gw10)
    };
    let b = WorkerConfig {
        worker: "b".into(),
        seed: 7,
        ..a.clone()
    };
    let (ra, rb) = tokio::join!(worker::run(&c, &a, never()), worker::run(&c, &b, never()));
    let (ra, rb) = (ra.unwrap(), rb.unwrap());
    let done = ra.completed + rb.completed;
    // Each checks the cost before asking: at most one trial each beyond the 4 needed.
    assert!((4..=5).contains(&done), "{ra:?} {rb:?}");
    let trials = c.get("/studies/shared/trials").await.unwrap();
    let trials = trials["trials"].as_array().unwrap();
    assert_eq!(trials.len(), done);
    let mut thetas: Vec<String> = trials.iter().map(|t| t["theta"].to_string()).collect();
    thetas.sort();
    thetas.dedup();
    assert_eq!(
        thetas.len(),
        done,
        "concurrent workers got different trials"
    );
    let workers: std::collections::BTreeSet<&str> =
        trials.iter().filter_map(|t| t["worker"].as_str()).collect();
    assert_eq!(workers.len(), 2, "{workers:?}");
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn waits_for_a_server_that_is_not_up_yet() {
    let std_listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = std_listener.local_addr().unwrap();
    drop(std_listener);
    let c = client(&format!("http://{addr}"));
    let cfg = WorkerConfig {
        max_trials: Some(1),
        ..config("late", Task::Key)
    };
    let run = tokio::spawn(async move { worker::run(&c, &cfg, never()).await });
    tokio::time::sleep(Duration::from_millis(300)).await;
    let listener = tokio::net::TcpListener::bind(addr).await.unwrap();
    let s = spawn_on(listener, tempfile::tempdir().unwrap()).await;
    let summary = run.await.unwrap().unwrap();
    assert_eq!(summary.completed, 1);
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stop_signal_abandons_the_live_trial() {
    let s = spawn_server().await;
    let c = client(&s.url);
    // A mountain-car study with one long budget: 50 agents for 200,000 steps, a run long
    // enough to be interrupted.
    let mut body = worker::create_study_body("mc-stop", Task::Mc, "besd", 0);
    body["budgets"] = serde_json::json!([200_000]);
    c.post("/studies", &body).await.unwrap();
    let cfg = config("mc-stop", Task::Mc);
    let watcher = c.clone();
    let stop = async move {
        loop {
            tokio::time::sleep(Duration::from_millis(50)).await;
            if let Ok(t) = watcher.get("/studies/mc-stop/trials").await {
                if t["trials"].as_array().is_some_and(|a| !a.is_empty()) {
                    // Let the suggestion's answer reach the worker first.
                    tokio::time::sleep(Duration::from_millis(200)).await;
                    return;
                }
            }
        }
    };
    let summary = worker::run(&c, &cfg, stop).await.unwrap();
    assert!(summary.interrupted);
    assert_eq!(summary.completed, 0);
    let trials = c.get("/studies/mc-stop/trials").await.unwrap();
    assert_eq!(trials["trials"][0]["state"], "abandoned");
    assert!(observations(&c, "mc-stop").await.is_empty());
    s.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn refuses_a_study_of_another_task_and_a_wrong_token() {
    let s = spawn_server().await;
    let c = client(&s.url);
    let body = worker::create_study_body("mc-study", Task::Mc, "besd", 0);
    c.post("/studies", &body).await.unwrap();
    let err = worker::run(&c, &config("mc-study", Task::Gw10), never())
        .await
        .unwrap_err();
    assert!(matches!(err, worker::WorkerError::Mismatch { .. }), "{err}");

    let wrong = Client::new(&s.url, Some("nope".into()), RetryPolicy::default()).unwrap();
    let err = worker::run(&wrong, &config("x", Task::Gw10), never())
        .await
        .unwrap_err();
    assert!(err.to_string().contains("401"), "{err}");
    s.stop().await;
}
