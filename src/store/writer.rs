//! Group commit: one thread owns the only writing connection. It takes every job queued while
//! the previous transaction was committing, runs each inside its own savepoint (so a refused
//! job leaves no trace and does not disturb its neighbours), commits once, and only then
//! answers the callers. Durable throughput grows with concurrency instead of collapsing into
//! "database is locked".
//!
//! The writer speaks to SQLite through rusqlite, synchronously on its own thread, where the
//! read pool uses sqlx. sqlx runs each connection on a worker thread of its own, and every
//! statement is a round trip to it: under load here one such hand-off took 88 µs (median)
//! while the statement itself takes a microsecond or two, so a batch of 15 imports took 6 ms
//! before its commit. On its own thread a whole batch runs without a single hand-off.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Arc;

use rusqlite::Connection;
use tokio::sync::{mpsc, oneshot, Mutex};

use super::{StoreError, StoreResult};

/// What to tell a caller once the batch's fate is known: `None` when it committed.
type Reply = Box<dyn FnOnce(Option<StoreError>) + Send>;

trait Job: Send {
    /// Runs the job; its own refusal, and how to answer its caller after the commit.
    fn run(self: Box<Self>, conn: &Connection) -> (Option<StoreError>, Reply);
    fn fail(self: Box<Self>, error: StoreError);
    /// The writer ends after the batch holding this job.
    fn is_stop(&self) -> bool {
        false
    }
}

struct Stop;

impl Job for Stop {
    fn run(self: Box<Self>, _conn: &Connection) -> (Option<StoreError>, Reply) {
        (None, Box::new(|_| {}))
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
    F: FnOnce(&Connection) -> StoreResult<T> + Send + 'static,
{
    fn run(self: Box<Self>, conn: &Connection) -> (Option<StoreError>, Reply) {
        let TypedJob { op, tx } = *self;
        // A bug in one job must not take the only writer down with it: its caller gets a 503
        // and the savepoint undoes whatever it had done.
        let outcome = catch_unwind(AssertUnwindSafe(|| op(conn))).unwrap_or_else(|_| {
            tracing::error!("a write job panicked; rolled back");
            Err(StoreError::Unavailable("a write job panicked".into()))
        });
        let refused = outcome.as_ref().err().cloned();
        let reply: Reply = Box::new(move |batch_error| {
            let _ = tx.send(match batch_error {
                Some(error) => Err(error),
                None => outcome,
            });
        });
        (refused, reply)
    }

    fn fail(self: Box<Self>, error: StoreError) {
        let _ = self.tx.send(Err(error));
    }
}

/// Jobs taken into one transaction at most; bounds the latency a batch adds.
const MAX_BATCH: usize = 512;

#[derive(Clone)]
pub(crate) struct Writer {
    jobs: mpsc::Sender<Box<dyn Job>>,
    /// Resolves when the writer's thread has closed the connection.
    closed: Arc<Mutex<Option<oneshot::Receiver<()>>>>,
}

impl Writer {
    /// Starts the writer's thread, which owns `conn` from now on.
    pub(crate) fn start(conn: Connection) -> StoreResult<Writer> {
        let (jobs, rx) = mpsc::channel(4 * MAX_BATCH);
        let (closed_tx, closed) = oneshot::channel();
        std::thread::Builder::new()
            .name("besd-writer".into())
            .spawn(move || {
                run(conn, rx);
                let _ = closed_tx.send(());
            })
            .map_err(|e| StoreError::Unavailable(format!("cannot start the writer: {e}")))?;
        Ok(Writer {
            jobs,
            closed: Arc::new(Mutex::new(Some(closed))),
        })
    }

    /// Runs `op` in the next transaction; resolves once that transaction is durable.
    pub(crate) async fn run<T, F>(&self, op: F) -> StoreResult<T>
    where
        T: Send + 'static,
        F: FnOnce(&Connection) -> StoreResult<T> + Send + 'static,
    {
        let (tx, rx) = oneshot::channel();
        let lost = || StoreError::Unavailable("the write was lost: the writer stopped".into());
        self.jobs
            .send(Box::new(TypedJob { op, tx }))
            .await
            .map_err(|_| lost())?;
        rx.await.map_err(|_| lost())?
    }

    /// Commits the jobs queued so far, then stops; later writes fail as unavailable.
    pub(crate) async fn close(&self) {
        let closed = self.closed.lock().await.take();
        if let Some(closed) = closed {
            if self.jobs.send(Box::new(Stop)).await.is_ok() {
                let _ = closed.await;
            }
        }
    }
}

fn run(conn: Connection, mut rx: mpsc::Receiver<Box<dyn Job>>) {
    let mut batch: Vec<Box<dyn Job>> = Vec::with_capacity(MAX_BATCH);
    while let Some(job) = rx.blocking_recv() {
        batch.push(job);
        while batch.len() < MAX_BATCH {
            match rx.try_recv() {
                Ok(job) => batch.push(job),
                Err(_) => break,
            }
        }
        let stop = batch.iter().any(|job| job.is_stop());
        batch.retain(|job| !job.is_stop());
        if !batch.is_empty() {
            commit_batch(&conn, std::mem::take(&mut batch));
        }
        if stop {
            break;
        }
    }
    // The last connection to close checkpoints the WAL into the main file.
    if let Err((_, error)) = conn.close() {
        tracing::error!(%error, "cannot close the writing connection");
    }
}

fn exec(conn: &Connection, sql: &str) -> StoreResult<()> {
    Ok(conn.execute_batch(sql)?)
}

fn commit_batch(conn: &Connection, batch: Vec<Box<dyn Job>>) {
    let start = std::time::Instant::now();
    let jobs_in_batch = batch.len();
    if let Err(error) = exec(conn, "BEGIN IMMEDIATE") {
        tracing::error!(%error, "cannot begin a write transaction");
        for job in batch {
            job.fail(error.clone());
        }
        return;
    }
    let mut replies = Vec::with_capacity(batch.len());
    let mut broken = None;
    let mut jobs = batch.into_iter();
    for job in jobs.by_ref() {
        if let Err(error) = exec(conn, "SAVEPOINT job") {
            broken = Some((error, Some(job)));
            break;
        }
        let (refused, reply) = job.run(conn);
        replies.push(reply);
        if conn.is_autocommit() {
            // SQLite rolled the whole transaction back itself (a full disk, an I/O error):
            // every job of the batch is lost, and the job's own error says why.
            let gone = || StoreError::Unavailable("SQLite rolled the transaction back".into());
            broken = Some((refused.unwrap_or_else(gone), None));
            break;
        }
        let closed = match refused {
            Some(_) => exec(conn, "ROLLBACK TO job; RELEASE job"),
            None => exec(conn, "RELEASE job"),
        };
        if let Err(error) = closed {
            broken = Some((error, None));
            break;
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
        None => exec(conn, "COMMIT"),
    };
    let error = match result {
        Ok(()) => None,
        Err(error) => {
            tracing::error!(%error, "write transaction failed; rolled back");
            if !conn.is_autocommit() {
                let _ = exec(conn, "ROLLBACK");
            }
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
    use super::*;
    use crate::error_code::ErrorCode;

    type Op = Box<dyn FnOnce(&Connection) -> StoreResult<()> + Send>;

    fn writer() -> Writer {
        let conn = Connection::open_in_memory().unwrap();
        conn.execute_batch("CREATE TABLE t (x INTEGER UNIQUE)")
            .unwrap();
        Writer::start(conn).unwrap()
    }

    fn insert(x: i64) -> Op {
        Box::new(move |c| {
            c.execute("INSERT INTO t (x) VALUES (?)", [x])?;
            Ok(())
        })
    }

    async fn stored(w: &Writer) -> Vec<i64> {
        w.run(|c| {
            let mut stmt = c.prepare("SELECT x FROM t ORDER BY x")?;
            let rows = stmt.query_map([], |row| row.get(0))?;
            Ok(rows.collect::<Result<_, _>>()?)
        })
        .await
        .unwrap()
    }

    /// Runs `ops` in one batch: a job holds the writer while they queue up behind it.
    async fn one_batch(w: &Writer, ops: Vec<Op>) -> Vec<StoreResult<()>> {
        let (release, gate) = std::sync::mpsc::channel::<()>();
        let (holding, started) = oneshot::channel();
        let held = tokio::spawn({
            let w = w.clone();
            async move {
                w.run(move |_| {
                    let _ = holding.send(());
                    Ok(gate.recv().is_ok())
                })
                .await
            }
        });
        started.await.unwrap();
        let count = ops.len();
        let jobs: Vec<_> = ops
            .into_iter()
            .map(|op| {
                let w = w.clone();
                tokio::spawn(async move { w.run(op).await })
            })
            .collect();
        while w.jobs.max_capacity() - w.jobs.capacity() < count {
            tokio::task::yield_now().await;
        }
        release.send(()).unwrap();
        assert!(held.await.unwrap().unwrap());
        let mut outcomes = Vec::new();
        for job in jobs {
            outcomes.push(job.await.unwrap());
        }
        outcomes
    }

    /// Jobs of one batch succeed or fail alone, and a panicking job leaves the writer alive.
    #[tokio::test]
    async fn jobs_of_one_batch_fail_alone_and_panics_do_not_stop_the_writer() {
        let w = writer();
        let refused: Op = Box::new(|c| {
            c.execute("INSERT INTO t (x) VALUES (50)", [])?;
            Err(StoreError::Invalid {
                code: ErrorCode::InvalidRequest,
                message: "after a write".into(),
            })
        });
        let panicking: Op = Box::new(|c| {
            c.execute("INSERT INTO t (x) VALUES (99)", [])?;
            panic!("a bug in a job");
        });
        let outcomes = one_batch(&w, vec![insert(1), refused, panicking, insert(2)]).await;
        assert!(outcomes[0].is_ok() && outcomes[3].is_ok(), "{outcomes:?}");
        assert!(matches!(outcomes[1], Err(StoreError::Invalid { .. })));
        assert!(
            matches!(&outcomes[2], Err(StoreError::Unavailable(m)) if m.contains("panicked")),
            "{:?}",
            outcomes[2]
        );
        assert_eq!(
            stored(&w).await,
            vec![1, 2],
            "the refused and the panicking jobs left nothing; their neighbours committed"
        );
        w.close().await;
        assert!(
            w.run(insert(3)).await.is_err(),
            "a closed writer takes no more jobs"
        );
    }

    /// When SQLite itself ends the transaction under a job (as on a full disk), no job of the
    /// batch is acknowledged and none of their writes lands, not even the later ones'.
    #[tokio::test]
    async fn a_transaction_rolled_back_under_a_job_fails_the_whole_batch() {
        let w = writer();
        let rolled_back: Op = Box::new(|c| {
            c.execute_batch("ROLLBACK")?;
            Ok(())
        });
        let outcomes = one_batch(&w, vec![insert(1), rolled_back, insert(2)]).await;
        assert!(
            outcomes.iter().all(|o| matches!(o,
                Err(StoreError::Unavailable(m)) if m.contains("rolled the transaction back"))),
            "{outcomes:?}"
        );
        assert_eq!(stored(&w).await, Vec::<i64>::new());
        w.run(insert(3)).await.unwrap();
        assert_eq!(stored(&w).await, vec![3], "the writer goes on");
    }
}
