//! The loop behind `besd run`: suggest → run the user's command → observe, for as long as it
//! is asked to. The command reads θ and τ from its environment and arguments ([`child`]) and
//! reports on stdout ([`report`]); checkpoints are posted as they arrive, so a run stopped
//! half-way still counts for the budgets it passed.
//!
//! A trial ends in one of three ways: complete (its result posted), failed (a non-zero exit,
//! a timeout, malformed output: the reason goes to `/trials/{id}/fail`), or abandoned (the
//! shutdown signal: the command's process group is stopped and the trial handed back). Every
//! post goes through [`Client`], which retries with one Idempotency-Key per result, and each
//! result is posted exactly once.
//!
//! [`child`]: super::child
//! [`report`]: super::report

use std::future::Future;
use std::io::Write;
use std::pin::Pin;
use std::process::ExitStatus;
use std::time::{Duration, Instant};

use reqwest::StatusCode;
use serde_json::{json, Value};
use tokio::sync::mpsc;
use tokio::task::JoinHandle;

use super::child::{check_names, Running, TrialInput, MAX_LINE};
use super::report::{Checkpoint, Score, Transcript};
use super::{abandon, check_study_name, handed, heartbeat_every, heartbeats, Handed};
use super::{read_study, Client, ClientError, StudyInfo, WorkerError};

/// What one exec worker does.
#[derive(Debug, Clone)]
pub struct ExecConfig {
    pub study: String,
    /// The body of `POST /studies` to create the study from if it does not exist.
    pub spec: Option<Value>,
    /// The program and its arguments, with `{name}`, `{tau}` and `{trial}` placeholders.
    pub command: Vec<String>,
    pub worker: String,
    /// How long one trial's command may run.
    pub timeout: Option<Duration>,
    /// Stop after this many trials, completed or failed.
    pub max_trials: Option<usize>,
    /// Stop asking for trials once the study's cumulative cost reaches this.
    pub max_cost: Option<f64>,
    /// Stop with an error after this many failed trials in a row: a broken command should
    /// not fail a whole study's worth of trials.
    pub max_failures: Option<usize>,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ExecSummary {
    pub completed: usize,
    pub failed: usize,
    /// The shutdown signal stopped the worker (a live trial, if any, was abandoned).
    pub interrupted: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum ExecError {
    #[error(transparent)]
    Client(#[from] ClientError),
    #[error(transparent)]
    Worker(#[from] WorkerError),
    #[error("study {0:?} does not exist; give --spec to create it")]
    NoStudy(String),
    #[error("the spec names the study {spec}, not {study:?}")]
    SpecName { spec: Value, study: String },
    #[error("study {study:?}: {why}")]
    Params { study: String, why: String },
    #[error("cannot run {program:?}: {source}")]
    Spawn {
        program: String,
        source: std::io::Error,
    },
    #[error("{count} trials failed in a row; the last: {reason}")]
    Failing { count: usize, reason: String },
}

/// Reads the study; with a spec, creates it first (a create identical to the study that
/// exists changes nothing, a different one is refused with 409).
async fn open_study(client: &Client, config: &ExecConfig) -> Result<StudyInfo, ExecError> {
    check_study_name(&config.study)?;
    if let Some(spec) = &config.spec {
        let mut body = spec.clone();
        match body.get("name") {
            None => {
                body["name"] = Value::from(config.study.as_str());
            }
            Some(name) if name.as_str() == Some(config.study.as_str()) => {}
            Some(name) => {
                return Err(ExecError::SpecName {
                    spec: name.clone(),
                    study: config.study.clone(),
                })
            }
        }
        client.post("/studies", &body).await?;
    }
    let view = match client.get(&format!("/studies/{}", config.study)).await {
        Ok(v) => v,
        Err(e) if e.status() == Some(StatusCode::NOT_FOUND) => {
            return Err(ExecError::NoStudy(config.study.clone()))
        }
        Err(e) => return Err(e.into()),
    };
    let study = read_study(&view)?;
    let names: Vec<&str> = study.names.iter().map(String::as_str).collect();
    check_names(&names).map_err(|why| ExecError::Params {
        study: config.study.clone(),
        why,
    })?;
    Ok(study)
}

/// How a trial ended, as the loop counts it.
#[derive(Debug)]
enum Outcome {
    Complete(Option<Score>),
    Failed(String),
    Interrupted,
}

/// Serves the study until `max_trials`, `max_cost`, too many failures or `shutdown`.
pub async fn run(
    client: &Client,
    config: &ExecConfig,
    shutdown: impl Future<Output = ()>,
) -> Result<ExecSummary, ExecError> {
    tokio::pin!(shutdown);
    let mut summary = ExecSummary::default();
    let mut study = tokio::select! {
        _ = &mut shutdown => return Ok(ExecSummary { interrupted: true, ..summary }),
        s = open_study(client, config) => s?,
    };
    let mut in_a_row = 0;
    loop {
        let trials = summary.completed + summary.failed;
        if config.max_trials.is_some_and(|m| trials >= m) {
            break;
        }
        if let Some(max) = config.max_cost {
            if trials > 0 {
                let view = client.get(&format!("/studies/{}", config.study)).await?;
                study.cumulative_cost = read_study(&view)?.cumulative_cost;
            }
            if study.cumulative_cost >= max {
                break;
            }
        }
        let request = json!({"study": config.study, "worker": config.worker, "count": 1});
        let asked = Instant::now();
        // Biased: an answer that has arrived is taken, so its trial can be given back.
        let answer = tokio::select! {
            biased;
            a = client.post("/suggest", &request) => a?,
            _ = &mut shutdown => return Ok(ExecSummary { interrupted: true, ..summary }),
        };
        let suggest_ms = asked.elapsed().as_secs_f64() * 1e3;
        let trial = handed(&answer)?;
        if trial.theta.len() != study.names.len() {
            return Err(WorkerError::Answer("POST /suggest", "theta").into());
        }
        let started = Instant::now();
        match run_trial(client, config, &study, &trial, shutdown.as_mut()).await? {
            Outcome::Complete(score) => {
                summary.completed += 1;
                in_a_row = 0;
                tracing::info!(
                    trial = trial.id,
                    theta = ?trial.theta,
                    tau = trial.tau,
                    y = score.map(|s| s.y),
                    suggest_ms,
                    run_ms = started.elapsed().as_secs_f64() * 1e3,
                    completed = summary.completed,
                    "observed"
                );
            }
            Outcome::Failed(reason) => {
                fail(client, trial.id, &reason).await;
                summary.failed += 1;
                in_a_row += 1;
                tracing::warn!(trial = trial.id, %reason, "trial failed");
                if config.max_failures.is_some_and(|m| in_a_row >= m) {
                    return Err(ExecError::Failing {
                        count: in_a_row,
                        reason,
                    });
                }
            }
            Outcome::Interrupted => {
                abandon(client, trial.id).await;
                summary.interrupted = true;
                return Ok(summary);
            }
        }
    }
    Ok(summary)
}

/// Why the command stopped being watched.
enum Stop {
    Exited(ExitStatus),
    Shutdown,
    Timeout,
    Malformed(String),
    Refused(ClientError),
}

/// After the command has exited, how long stdout may stay open: a process that left the
/// group (setsid) can hold it forever.
const DRAIN: Duration = Duration::from_secs(2);

/// On shutdown, how long the checkpoints already read may take to post.
const FLUSH: Duration = Duration::from_secs(5);

/// A task that is cancelled with the trial it belongs to.
struct Aborting<T>(JoinHandle<T>);

impl<T> Drop for Aborting<T> {
    fn drop(&mut self) {
        self.0.abort();
    }
}

async fn run_trial<F: Future<Output = ()>>(
    client: &Client,
    config: &ExecConfig,
    study: &StudyInfo,
    trial: &Handed,
    mut shutdown: Pin<&mut F>,
) -> Result<Outcome, ExecError> {
    let input = TrialInput {
        study: &config.study,
        trial: trial.id,
        tau: trial.tau,
        params: study
            .names
            .iter()
            .map(String::as_str)
            .zip(trial.theta.iter())
            .collect(),
    };
    let (mut child, mut stdout) = match Running::spawn(&config.command, &input) {
        Ok(spawned) => spawned,
        Err(source) => {
            let program = config.command[0].clone();
            fail(
                client,
                trial.id,
                &format!("cannot run {program:?}: {source}"),
            )
            .await;
            return Err(ExecError::Spawn { program, source });
        }
    };
    tracing::debug!(trial = trial.id, pid = child.pid(), "started the command");
    let _beats = Aborting(tokio::spawn(heartbeats(
        client.clone(),
        trial.id,
        heartbeat_every(study.lease_seconds),
    )));
    let (tx, rx) = mpsc::unbounded_channel();
    let mut poster = Aborting(tokio::spawn(post_checkpoints(
        client.clone(),
        config.study.clone(),
        trial.id,
        rx,
    )));
    let mut transcript = Transcript::new(&study.budgets, trial.tau);
    let deadline = async {
        match config.timeout {
            Some(t) => tokio::time::sleep(t).await,
            None => std::future::pending().await,
        }
    };
    tokio::pin!(deadline);
    let drain = tokio::time::sleep(Duration::MAX);
    tokio::pin!(drain);
    let (mut exit, mut eof) = (None, false);
    let stop = loop {
        if let (Some(status), true) = (exit, eof) {
            break Stop::Exited(status);
        }
        tokio::select! {
            biased;
            _ = &mut shutdown => break Stop::Shutdown,
            _ = &mut deadline => break Stop::Timeout,
            posted = &mut poster.0 => match posted {
                Ok(Err(e)) => break Stop::Refused(e),
                // The poster ends early only on an error while its channel is open.
                _ => unreachable!("the checkpoint poster outlives its channel"),
            },
            line = stdout.next(), if !eof => match line {
                Ok(Some(line)) => {
                    // The command's own output passes through; a closed stdout is no reason to stop.
                    let _ = writeln!(std::io::stdout(), "{}", line.text);
                    if line.cut && line.text.trim_start().starts_with('{') {
                        break Stop::Malformed(format!(
                            "an output line longer than {} KiB starts with {{",
                            MAX_LINE / 1024
                        ));
                    }
                    match transcript.feed(&line.text) {
                        Ok(Some(c)) => {
                            let _ = tx.send(c);
                        }
                        Ok(None) => {}
                        Err(why) => break Stop::Malformed(why),
                    }
                }
                Ok(None) | Err(_) => eof = true,
            },
            status = child.wait(), if exit.is_none() => {
                exit = Some(status.map_err(|source| ExecError::Spawn {
                    program: config.command[0].clone(),
                    source,
                })?);
                drain.as_mut().reset(tokio::time::Instant::now() + DRAIN);
            },
            _ = &mut drain, if exit.is_some() && !eof => eof = true,
        }
    };
    drop(tx);
    let outcome = match stop {
        Stop::Shutdown => {
            child.stop().await;
            if tokio::time::timeout(FLUSH, flush(&mut poster))
                .await
                .is_err()
            {
                tracing::warn!(trial = trial.id, "gave up posting checkpoints on shutdown");
            }
            return Ok(Outcome::Interrupted);
        }
        Stop::Timeout => {
            child.stop().await;
            flush(&mut poster).await;
            let t = config.timeout.expect("a deadline only with a timeout");
            Outcome::Failed(with_tail(
                format!("timed out after {} s", t.as_secs_f64()),
                &child.stderr_tail(),
            ))
        }
        Stop::Malformed(why) => {
            child.stop().await;
            flush(&mut poster).await;
            Outcome::Failed(format!("malformed output: {why}"))
        }
        Stop::Refused(e) => {
            child.stop().await;
            Outcome::Failed(format!("the server refused a checkpoint: {e}"))
        }
        Stop::Exited(status) => {
            // Every checkpoint is posted before the result, so a result never overtakes one.
            match (&mut poster.0).await {
                Ok(Ok(())) => finish(client, config, trial, status, &transcript, &child).await?,
                Ok(Err(e @ ClientError::Api { .. })) => {
                    Outcome::Failed(format!("the server refused a checkpoint: {e}"))
                }
                Ok(Err(e)) => return Err(e.into()),
                Err(_) => unreachable!("the checkpoint poster does not panic"),
            }
        }
    };
    Ok(outcome)
}

/// The end of a run whose command exited by itself.
async fn finish(
    client: &Client,
    config: &ExecConfig,
    trial: &Handed,
    status: ExitStatus,
    transcript: &Transcript,
    child: &Running,
) -> Result<Outcome, ExecError> {
    if !status.success() {
        return Ok(Outcome::Failed(with_tail(
            status.to_string(),
            &child.stderr_tail(),
        )));
    }
    let score = match transcript.finish() {
        Err(why) => return Ok(Outcome::Failed(format!("malformed output: {why}"))),
        Ok(None) => return Ok(Outcome::Complete(None)),
        Ok(Some(score)) => score,
    };
    let mut body = json!({"study": config.study, "trial": trial.id, "y": score.y});
    if let Some(v) = score.y_var {
        body["y_var"] = Value::from(v);
    }
    match client.post("/observe", &body).await {
        Ok(_) => Ok(Outcome::Complete(Some(score))),
        Err(e) if conflicting(&e) => {
            tracing::warn!(trial = trial.id, error = %e, "the trial already has another result");
            Ok(Outcome::Complete(None))
        }
        Err(e @ ClientError::Api { .. }) => Ok(Outcome::Failed(format!(
            "the server refused the result: {e}"
        ))),
        Err(e) => Err(e.into()),
    }
}

/// A result the trial already has with another score: the first one stands (a restarted
/// worker rerunning the trial it was handed back, say).
fn conflicting(e: &ClientError) -> bool {
    matches!(e, ClientError::Api { code, .. } if code == "conflicting_result")
}

/// Posts each checkpoint as it is read, in order, until the channel closes.
async fn post_checkpoints(
    client: Client,
    study: String,
    trial: i64,
    mut rx: mpsc::UnboundedReceiver<Checkpoint>,
) -> Result<(), ClientError> {
    while let Some(c) = rx.recv().await {
        let mut result = json!({"tau": c.tau, "y": c.score.y});
        if let Some(v) = c.score.y_var {
            result["y_var"] = Value::from(v);
        }
        let body = json!({"study": study, "trial": trial, "results": [result]});
        match client.post("/observe", &body).await {
            Ok(_) => tracing::debug!(trial, tau = c.tau, y = c.score.y, "checkpoint posted"),
            Err(e) if conflicting(&e) => {
                tracing::warn!(trial, error = %e, "the checkpoint already has another score")
            }
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

/// Waits for the checkpoints already read to be posted.
async fn flush(poster: &mut Aborting<Result<(), ClientError>>) {
    if let Ok(Err(e)) = (&mut poster.0).await {
        tracing::warn!(error = %e, "could not post a checkpoint");
    }
}

/// A reason with the tail of the command's stderr, if it wrote any.
fn with_tail(what: String, tail: &str) -> String {
    if tail.is_empty() {
        what
    } else {
        format!("{what}; stderr: {tail}")
    }
}

/// The server keeps reasons of at most this many characters.
const MAX_REASON: usize = 2000;

async fn fail(client: &Client, trial: i64, reason: &str) {
    let reason: String = if reason.chars().count() > MAX_REASON {
        let mut r: String = reason.chars().take(MAX_REASON - 1).collect();
        r.push('…');
        r
    } else {
        reason.to_string()
    };
    if let Err(e) = client
        .post(&format!("/trials/{trial}/fail"), &json!({"reason": reason}))
        .await
    {
        tracing::warn!(trial, error = %e, "could not mark the trial failed");
    }
}
