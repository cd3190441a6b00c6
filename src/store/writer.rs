//! Group commit: one task owns the only writing connection. It takes every job queued while
//! the previous transaction was committing, runs each inside its own savepoint (so a refused
//! job leaves no trace and does not disturb its neighbours), commits once, and only then
//! answers the callers. Durable throughput grows with concurrency instead of collapsing into
//! "database is locked".

use std::future::Future;
use std::panic::AssertUnwindSafe;
use std::pin::Pin;
use std::sync::Arc;

use futures_util::FutureExt;
use sqlx::{Connection, SqliteConnection};
use tokio::sync::{mpsc, oneshot, Mutex};
use tokio::task::JoinHandle;

use super::{StoreError, StoreResult};

/// A future that borrows the writer's connection.
pub type OpFuture<'c, T> = Pin<Box<dyn Future<Output = StoreResult<T>> + Send + 'c>>;

/// What to tell a caller once the batch's fate is known: `None` when it committed.
type Reply = Box<dyn FnOnce(Option<StoreError>) + Send>;

trait Job: Send {
    fn run<'c>(
        self: Box<Self>,
        conn: &'c mut SqliteConnection,
    ) -> Pin<Box<dyn Future<Output = (Option<StoreError>, Reply)> + Send + 'c>>;
    fn fail(self: Box<Self>, error: StoreError);
    /// The writer ends after the batch holding this job.
    fn is_stop(&self) -> bool {
        false
    }
}

struct Stop;

impl Job for Stop {
    fn run<'c>(
        self: Box<Self>,
        _conn: &'c mut SqliteConnection,
    ) -> Pin<Box<dyn Future<Output = (Option<StoreError>, Reply)> + Send + 'c>> {
        Box::pin(async { (None, Box::new(|_| {}) as Reply) })
    }
    fn fail(self: Box<Self>, _error: StoreError) {}
    fn is_stop(&self) -> bool {
        true
    }
}

struct TypedJob<T, F> {
    op: F,
    tx: oneshot::Sender<StoreResult<T>>,
}

impl<T, F> Job for TypedJob<T, F>
where
    T: Send + 'static,
    F: for<'c> FnOnce(&'c mut SqliteConnection) -> OpFuture<'c, T> + Send + 'static,
{
    fn run<'c>(
        self: Box<Self>,
        conn: &'c mut SqliteConnection,
    ) -> Pin<Box<dyn Future<Output = (Option<StoreError>, Reply)> + Send + 'c>> {
        let TypedJob { op, tx } = *self;
        Box::pin(async move {
            let outcome = op(conn).await;
            let refused = outcome.as_ref().err().cloned();
            let reply: Reply = Box::new(move |batch_error| {
                let _ = tx.send(match batch_error {
                    Some(error) => Err(error),
                    None => outcome,
                });
            });
            (refused, reply)
        })
    }

    fn fail(self: Box<Self>, error: StoreError) {
        let _ = self.tx.send(Err(error));
    }
}

/// Jobs taken into one transaction at most; bounds the latency a batch adds.
const MAX_BATCH: usize = 512;

#[derive(Clone)]
pub struct Writer {
    jobs: mpsc::Sender<Box<dyn Job>>,
    task: Arc<Mutex<Option<JoinHandle<()>>>>,
}

impl Writer {
    pub fn start(conn: SqliteConnection) -> Writer {
        let (jobs, rx) = mpsc::channel(4 * MAX_BATCH);
        let task = tokio::spawn(run(conn, rx));
        Writer {
            jobs,
            task: Arc::new(Mutex::new(Some(task))),
        }
    }

    /// Runs `op` in the next transaction; resolves once that transaction is durable.
    pub async fn run<T, F>(&self, op: F) -> StoreResult<T>
    where
        T: Send + 'static,
        F: for<'c> FnOnce(&'c mut SqliteConnection) -> OpFuture<'c, T> + Send + 'static,
    {
        let (tx, rx) = oneshot::channel();
        let closed = || StoreError::Unavailable("the write was lost: the writer stopped".into());
        self.jobs
            .send(Box::new(TypedJob { op, tx }))
            .await
            .map_err(|_| closed())?;
        rx.await.map_err(|_| closed())?
    }

    /// Commits the jobs queued so far, then stops; later writes fail as unavailable.
    pub async fn close(&self) {
        let task = self.task.lock().await.take();
        if let Some(task) = task {
            if self.jobs.send(Box::new(Stop)).await.is_ok() {
                let _ = task.await;
            }
        }
    }
}

/// Runs `sql`, which may be several statements, in one round trip.
async fn exec(conn: &mut SqliteConnection, sql: &'static str) -> StoreResult<()> {
    sqlx::query(sql).execute(conn).await?;
    Ok(())
}

async fn run(mut conn: SqliteConnection, mut rx: mpsc::Receiver<Box<dyn Job>>) {
    let mut batch: Vec<Box<dyn Job>> = Vec::with_capacity(MAX_BATCH);
    while rx.recv_many(&mut batch, MAX_BATCH).await > 0 {
        let stop = batch.iter().any(|job| job.is_stop());
        batch.retain(|job| !job.is_stop());
        if !batch.is_empty() {
            commit_batch(&mut conn, std::mem::take(&mut batch)).await;
        }
        if stop {
            break;
        }
    }
    let _ = conn.close().await;
}

async fn commit_batch(conn: &mut SqliteConnection, batch: Vec<Box<dyn Job>>) {
    let start = std::time::Instant::now();
    let jobs_in_batch = batch.len();
    if let Err(error) = exec(conn, "BEGIN IMMEDIATE").await {
        tracing::error!(%error, "cannot begin a write transaction");
        for job in batch {
            job.fail(error.clone());
        }
        return;
    }
    let mut replies = Vec::with_capacity(batch.len());
    let mut broken = None;
    let mut jobs = batch.into_iter();
    // Every statement is a round trip to the connection's thread, which costs more than the
    // statement itself: closing one job's savepoint and opening the next is one round trip,
    // and COMMIT closes the last.
    let mut open = "SAVEPOINT job";
    for job in jobs.by_ref() {
        if let Err(error) = exec(conn, open).await {
            broken = Some((error, Some(job)));
            break;
        }
        open = "RELEASE job; SAVEPOINT job";
        // A bug in one job must not take the only writer down with it: its caller loses the
        // answer (503) and the savepoint undoes whatever it had done.
        let ran = AssertUnwindSafe(job.run(conn)).catch_unwind().await;
        let refused = match ran {
            Ok((refused, reply)) => {
                replies.push(reply);
                refused
            }
            Err(_) => {
                tracing::error!("a write job panicked; rolled back");
                Some(StoreError::Unavailable("a write job panicked".into()))
            }
        };
        if let Some(cause) = refused {
            // SQLite rolls the whole transaction back itself on some errors (a full disk,
            // I/O): the savepoint is gone then, and the job's own error is the one to report.
            if let Err(error) = exec(conn, "ROLLBACK TO job").await.map_err(|_| cause) {
                broken = Some((error, None));
                break;
            }
        }
    }
    let result = match broken {
        Some((error, job)) => {
            if let Some(job) = job {
                job.fail(error.clone());
            }
            for job in jobs {
                job.fail(error.clone());
            }
            Err(error)
        }
        None => exec(conn, "COMMIT").await,
    };
    let error = match result {
        Ok(()) => None,
        Err(error) => {
            tracing::error!(%error, "write transaction failed; rolled back");
            let _ = exec(conn, "ROLLBACK").await;
            Some(error)
        }
    };
    tracing::trace!(
        jobs = jobs_in_batch,
        ms = start.elapsed().as_secs_f64() * 1e3,
        "batch committed"
    );
    for reply in replies {
        reply(error.clone());
    }
}

#[cfg(test)]
mod tests {
    use sqlx::Connection;

    use super::*;

    async fn insert(w: &Writer, x: i64) -> StoreResult<()> {
        w.run(move |c| {
            Box::pin(async move {
                sqlx::query("INSERT INTO t (x) VALUES (?)")
                    .bind(x)
                    .execute(&mut *c)
                    .await?;
                Ok(())
            })
        })
        .await
    }

    /// Jobs of one batch succeed or fail alone, and a panicking job leaves the writer alive.
    #[tokio::test]
    async fn jobs_fail_alone_and_panics_do_not_stop_the_writer() {
        let mut conn = SqliteConnection::connect("sqlite::memory:").await.unwrap();
        sqlx::query("CREATE TABLE t (x INTEGER UNIQUE)")
            .execute(&mut conn)
            .await
            .unwrap();
        let w = Writer::start(conn);
        let panicking = w.run(|c| {
            Box::pin(async move {
                sqlx::query("INSERT INTO t (x) VALUES (99)")
                    .execute(&mut *c)
                    .await?;
                if c.ping().await.is_ok() {
                    panic!("a bug in a job");
                }
                Ok(())
            })
        });
        let (a, dup, b, p) = tokio::join!(insert(&w, 1), insert(&w, 1), insert(&w, 2), panicking);
        assert!(a.is_ok() && b.is_ok());
        assert!(dup.is_err(), "the unique index refuses the second 1");
        assert!(matches!(p, Err(StoreError::Unavailable(_))));
        let rows: Vec<i64> = w
            .run(|c| {
                Box::pin(async move {
                    Ok(sqlx::query_scalar("SELECT x FROM t ORDER BY x")
                        .fetch_all(&mut *c)
                        .await?)
                })
            })
            .await
            .unwrap();
        assert_eq!(
            rows,
            vec![1, 2],
            "the refused and the panicking jobs left nothing"
        );
        w.close().await;
        assert!(
            insert(&w, 3).await.is_err(),
            "a closed writer takes no more jobs"
        );
    }
}
