//! The HTTP worker loop behind `besd worker`: suggest → simulate → observe, for as long as it
//! is asked to. Each trial trains the task's r agents in a freshly drawn environment ξ and
//! reports the score at every study budget up to the trial's τ (one run passes them all), so
//! any number of workers on any number of machines can serve one study.
//!
//! Robustness: every request is retried on connection errors and 5xx answers with the same
//! Idempotency-Key ([`client`]), the lease is kept alive by heartbeats while the agents train,
//! and a shutdown signal (Ctrl-C) abandons the live trial so the study hands it out again.

mod child;
pub mod client;
pub mod exec;
mod report;

use std::future::Future;
use std::time::Duration;

use serde_json::{json, Value};

pub use client::{Client, ClientError, RetryPolicy};

use crate::rl::{simulate_trial, RlError, Task};

/// What one worker does.
#[derive(Debug, Clone)]
pub struct WorkerConfig {
    pub study: String,
    pub task: Task,
    /// The name sent with `/suggest`: a worker that restarts under the same name gets its
    /// live trials back first.
    pub worker: String,
    /// Stop after this many completed trials.
    pub max_trials: Option<usize>,
    /// Stop asking for trials once the study's cumulative cost reaches this.
    pub max_cost: Option<f64>,
    /// Trial `id` simulates environment and agents seeded from (seed, id).
    pub seed: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WorkerSummary {
    pub completed: usize,
    /// The shutdown signal stopped the worker (a live trial, if any, was abandoned).
    pub interrupted: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum WorkerError {
    #[error(transparent)]
    Client(#[from] ClientError),
    #[error("study {study:?} does not fit task {task}: {why}")]
    Mismatch {
        study: String,
        task: Task,
        why: String,
    },
    #[error("study name {0:?} must match [A-Za-z0-9._-]{{1,64}} and not be . or ..")]
    BadStudyName(String),
    #[error("the server's answer to {0} is missing or has a malformed {1:?}")]
    Answer(&'static str, &'static str),
    #[error("simulating trial {trial}")]
    Simulation { trial: i64, source: RlError },
}

/// The study budgets a run to `tau` passes: every one up to and including `tau`.
pub fn budgets_up_to(budgets: &[u64], tau: u64) -> Vec<u64> {
    budgets.iter().copied().filter(|&b| b <= tau).collect()
}

/// The study name rule of docs/api.md, checked here because the name goes into URL paths.
pub fn check_study_name(name: &str) -> Result<(), WorkerError> {
    let ok = (1..=64).contains(&name.len())
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"._-".contains(&b))
        && name != "."
        && name != "..";
    if ok {
        Ok(())
    } else {
        Err(WorkerError::BadStudyName(name.to_string()))
    }
}

/// The body of `POST /studies` for a study of `task`: its box, its budgets (costs = budgets),
/// minimise, and checkpoints, since one simulated run reports every budget it passes.
pub fn create_study_body(name: &str, task: Task, strategy: &str, seed: u64) -> Value {
    let space: Vec<Value> = task
        .space()
        .params()
        .iter()
        .map(|p| json!({"name": p.name, "low": p.lo(), "high": p.hi()}))
        .collect();
    json!({
        "name": name,
        "space": space,
        "budgets": task.budgets(),
        "goal": "minimize",
        "strategy": strategy,
        "seed": seed,
        "checkpoints": true,
        "task": task.name(),
    })
}

/// What the worker needs to know of the study.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyInfo {
    /// The parameters' names, in space order.
    pub names: Vec<String>,
    pub budgets: Vec<u64>,
    pub lease_seconds: u64,
    pub cumulative_cost: f64,
}

/// Reads the study, creating it for the task (with the default strategy) if it does not exist.
pub async fn ensure_study(
    client: &Client,
    config: &WorkerConfig,
) -> Result<StudyInfo, WorkerError> {
    check_study_name(&config.study)?;
    let path = format!("/studies/{}", config.study);
    let view = match client.get(&path).await {
        Ok(v) => v,
        Err(e) if e.status() == Some(reqwest::StatusCode::NOT_FOUND) => {
            let body = create_study_body(&config.study, config.task, "besd", 0);
            let v = client.post("/studies", &body).await?;
            tracing::info!(study = %config.study, task = %config.task, "created the study");
            v
        }
        Err(e) => return Err(e.into()),
    };
    study_info(&view, config)
}

fn study_info(view: &Value, config: &WorkerConfig) -> Result<StudyInfo, WorkerError> {
    const WHAT: &str = "GET /studies/{name}";
    let mismatch = |why: String| WorkerError::Mismatch {
        study: config.study.clone(),
        task: config.task,
        why,
    };
    let space = view["space"]
        .as_array()
        .ok_or(WorkerError::Answer(WHAT, "space"))?;
    let task_space = config.task.space();
    if space.len() != task_space.dim() {
        return Err(mismatch(format!(
            "it has {} parameters, the task {}",
            space.len(),
            task_space.dim()
        )));
    }
    for (p, q) in space.iter().zip(task_space.params()) {
        let (low, high) = (p["low"].as_f64(), p["high"].as_f64());
        let (Some(low), Some(high)) = (low, high) else {
            return Err(WorkerError::Answer(WHAT, "space"));
        };
        let typed = p.get("type").is_some_and(|t| t != "float") || p.get("scale").is_some();
        if typed {
            return Err(mismatch(
                "the task's parameters are linear floats".to_string(),
            ));
        }
        if low < q.lo() || high > q.hi() {
            return Err(mismatch(format!(
                "parameter [{low}, {high}] leaves the task's [{}, {}]",
                q.lo(),
                q.hi()
            )));
        }
    }
    read_study(view)
}

/// The parts of a `GET /studies/{name}` answer every worker needs.
pub(crate) fn read_study(view: &Value) -> Result<StudyInfo, WorkerError> {
    const WHAT: &str = "GET /studies/{name}";
    let names = view["space"]
        .as_array()
        .and_then(|s| {
            s.iter()
                .map(|p| p["name"].as_str().map(str::to_string))
                .collect()
        })
        .ok_or(WorkerError::Answer(WHAT, "space"))?;
    let budgets = view["budgets"]
        .as_array()
        .and_then(|b| b.iter().map(Value::as_u64).collect())
        .ok_or(WorkerError::Answer(WHAT, "budgets"))?;
    Ok(StudyInfo {
        names,
        budgets,
        lease_seconds: view["lease_seconds"]
            .as_u64()
            .ok_or(WorkerError::Answer(WHAT, "lease_seconds"))?,
        cumulative_cost: view["cumulative_cost"]
            .as_f64()
            .ok_or(WorkerError::Answer(WHAT, "cumulative_cost"))?,
    })
}

/// A trial handed out by `/suggest`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Handed {
    pub(crate) id: i64,
    /// The user's values: numbers, or strings for categorical parameters.
    pub(crate) theta: Vec<Value>,
    pub(crate) tau: u64,
}

impl Handed {
    /// θ as numbers, for the simulated tasks (whose parameters are floats).
    fn numbers(&self) -> Result<Vec<f64>, WorkerError> {
        self.theta
            .iter()
            .map(Value::as_f64)
            .collect::<Option<Vec<f64>>>()
            .ok_or(WorkerError::Answer("POST /suggest", "theta"))
    }
}

pub(crate) fn handed(answer: &Value) -> Result<Handed, WorkerError> {
    const WHAT: &str = "POST /suggest";
    let t = &answer["trials"][0];
    Ok(Handed {
        id: t["trial"]
            .as_i64()
            .ok_or(WorkerError::Answer(WHAT, "trial"))?,
        theta: t["theta"]
            .as_array()
            .filter(|a| a.iter().all(|v| v.is_number() || v.is_string()))
            .cloned()
            .ok_or(WorkerError::Answer(WHAT, "theta"))?,
        tau: t["tau"].as_u64().ok_or(WorkerError::Answer(WHAT, "tau"))?,
    })
}

/// How often to heartbeat: a third of the lease, between 1 s and 10 min.
pub(crate) fn heartbeat_every(lease_seconds: u64) -> Duration {
    Duration::from_secs((lease_seconds / 3).clamp(1, 600))
}

/// The seed of trial `trial` for a worker seeded `seed` (SplitMix64's finaliser: distinct
/// pairs give unrelated streams).
pub fn trial_seed(seed: u64, trial: i64) -> u64 {
    crate::seed::finalise(seed ^ (trial as u64).wrapping_mul(crate::seed::GOLDEN))
}

/// Serves the study until `max_trials`, `max_cost` or `shutdown`.
pub async fn run(
    client: &Client,
    config: &WorkerConfig,
    shutdown: impl Future<Output = ()>,
) -> Result<WorkerSummary, WorkerError> {
    tokio::pin!(shutdown);
    let interrupted = |completed| {
        Ok(WorkerSummary {
            completed,
            interrupted: true,
        })
    };
    let mut info = tokio::select! {
        _ = &mut shutdown => return interrupted(0),
        info = ensure_study(client, config) => info?,
    };
    let mut completed = 0;
    loop {
        if config.max_trials.is_some_and(|m| completed >= m) {
            break;
        }
        if let Some(max) = config.max_cost {
            if completed > 0 {
                let view = client.get(&format!("/studies/{}", config.study)).await?;
                info = study_info(&view, config)?;
            }
            if info.cumulative_cost >= max {
                break;
            }
        }
        let request = json!({"study": config.study, "worker": config.worker, "count": 1});
        // Biased: an answer that has arrived is taken, so its trial can be given back.
        let answer = tokio::select! {
            biased;
            a = client.post("/suggest", &request) => a?,
            _ = &mut shutdown => return interrupted(completed),
        };
        let trial = handed(&answer)?;
        let report = budgets_up_to(&info.budgets, trial.tau);
        let (tx, rx) = tokio::sync::oneshot::channel();
        let (task, theta, seed) = (
            config.task,
            trial.numbers()?,
            trial_seed(config.seed, trial.id),
        );
        let budgets = report.clone();
        // A plain thread, not spawn_blocking: the runtime must not wait for an abandoned run.
        std::thread::spawn(move || {
            let _ = tx.send(simulate_trial(task, &theta, &budgets, seed));
        });
        let beats = tokio::spawn(heartbeats(
            client.clone(),
            trial.id,
            heartbeat_every(info.lease_seconds),
        ));
        let outcome = tokio::select! {
            _ = &mut shutdown => None,
            r = rx => Some(r),
        };
        beats.abort();
        let checkpoints = match outcome {
            None => {
                abandon(client, trial.id).await;
                return interrupted(completed);
            }
            Some(Err(_)) => unreachable!("the simulation thread always sends"),
            Some(Ok(Err(source))) => {
                let reason = json!({"reason": source.to_string()});
                if let Err(e) = client
                    .post(&format!("/trials/{}/fail", trial.id), &reason)
                    .await
                {
                    tracing::warn!(trial = trial.id, error = %e, "could not mark the trial failed");
                }
                return Err(WorkerError::Simulation {
                    trial: trial.id,
                    source,
                });
            }
            Some(Ok(Ok(c))) => c,
        };
        let results: Vec<Value> = checkpoints
            .iter()
            .map(|c| json!({"tau": c.tau, "y": c.y, "y_var": c.y_var}))
            .collect();
        let observe = json!({"study": config.study, "trial": trial.id, "results": results});
        tokio::select! {
            biased;
            r = client.post("/observe", &observe) => { r?; }
            _ = &mut shutdown => return interrupted(completed),
        }
        completed += 1;
        let last = checkpoints.last().expect("at least the trial's own budget");
        tracing::info!(
            trial = trial.id,
            theta = ?trial.theta,
            tau = trial.tau,
            y = last.y,
            steps = last.steps_mean,
            completed,
            "observed"
        );
    }
    Ok(WorkerSummary {
        completed,
        interrupted: false,
    })
}

/// Keeps the lease alive until aborted; a trial whose lease is gone (409) needs no more.
pub(crate) async fn heartbeats(client: Client, trial: i64, every: Duration) {
    let path = format!("/trials/{trial}/heartbeat");
    loop {
        tokio::time::sleep(every).await;
        match client.post_empty(&path).await {
            Ok(_) => tracing::debug!(trial, "heartbeat"),
            Err(e) => {
                tracing::warn!(trial, error = %e, "heartbeat failed");
                if e.status().is_some() {
                    return;
                }
            }
        }
    }
}

pub(crate) async fn abandon(client: &Client, trial: i64) {
    match client.post_empty(&format!("/trials/{trial}/abandon")).await {
        Ok(_) => tracing::info!(trial, "abandoned the live trial"),
        // 409: it was already finished or expired: nothing to give back.
        Err(e) => tracing::warn!(trial, error = %e, "could not abandon the trial"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn budgets_up_to_tau() {
        assert_eq!(budgets_up_to(&[200, 600, 1000], 600), vec![200, 600]);
        assert_eq!(budgets_up_to(&[200, 600, 1000], 1000), vec![200, 600, 1000]);
        assert_eq!(budgets_up_to(&[200, 600, 1000], 200), vec![200]);
    }

    #[test]
    fn study_names_follow_the_api_rule() {
        for ok in ["a", "gw10-besd_s1.v2", &"x".repeat(64)] {
            assert!(check_study_name(ok).is_ok(), "{ok}");
        }
        for bad in ["", ".", "..", "a/b", "a b", "é", &"x".repeat(65)] {
            assert!(check_study_name(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_study_body_describes_the_task() {
        let b = create_study_body("s", Task::Mc, "besd", 3);
        assert_eq!(b["budgets"], json!([4000, 7000, 10000]));
        assert_eq!(
            b["space"][1],
            json!({"name": "x2", "low": -1.2, "high": 0.6})
        );
        assert_eq!(b["checkpoints"], true);
        assert_eq!(b["task"], "mc");
        assert_eq!(b["goal"], "minimize");
    }

    fn config(task: Task) -> WorkerConfig {
        WorkerConfig {
            study: "s".into(),
            task,
            worker: "w".into(),
            max_trials: None,
            max_cost: None,
            seed: 0,
        }
    }

    #[test]
    fn study_info_checks_the_box_against_the_task() {
        let mut view = create_study_body("s", Task::Gw10, "besd", 0);
        view["lease_seconds"] = json!(60);
        view["cumulative_cost"] = json!(1200.0);
        let info = study_info(&view, &config(Task::Gw10)).unwrap();
        assert_eq!(info.budgets, vec![200, 600, 1000]);
        assert_eq!((info.lease_seconds, info.cumulative_cost), (60, 1200.0));
        assert!(matches!(
            study_info(&view, &config(Task::Mc)),
            Err(WorkerError::Mismatch { .. })
        ));
        view["space"][0]["high"] = json!(12.0);
        assert!(matches!(
            study_info(&view, &config(Task::Gw10)),
            Err(WorkerError::Mismatch { .. })
        ));
        view["space"] = json!("nope");
        assert!(matches!(
            study_info(&view, &config(Task::Gw10)),
            Err(WorkerError::Answer(_, "space"))
        ));
    }

    #[test]
    fn heartbeats_come_three_times_per_lease() {
        assert_eq!(heartbeat_every(3600), Duration::from_secs(600));
        assert_eq!(heartbeat_every(90), Duration::from_secs(30));
        assert_eq!(heartbeat_every(1), Duration::from_secs(1));
    }

    #[test]
    fn suggest_answers_are_parsed() {
        let a = json!({"trials": [{"trial": 7, "theta": [1.0, 2.5], "tau": 600,
            "lease_expires_at": "x", "phase": "model"}]});
        assert_eq!(
            handed(&a).unwrap(),
            Handed {
                id: 7,
                theta: vec![json!(1.0), json!(2.5)],
                tau: 600
            }
        );
        let mixed = json!({"trials": [{"trial": 8, "theta": [3, "Ni", 0.5], "tau": 1}]});
        assert_eq!(
            handed(&mixed).unwrap().theta,
            vec![json!(3), json!("Ni"), json!(0.5)]
        );
        assert!(handed(&mixed).unwrap().numbers().is_err());
        assert!(handed(&json!({"trials": []})).is_err());
    }
}
