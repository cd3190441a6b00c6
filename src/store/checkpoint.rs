//! Copies the WAL into the main database file from a connection of its own. Left to SQLite's
//! default (the committing connection checkpoints every 1000 pages), one of the writer's
//! commits would pay for the copy and its fsyncs while every queued write waited behind it;
//! beside the writer, a checkpoint only shares the disk with it.

use std::time::Duration;

use sqlx::{Connection, SqliteConnection};
use tokio::sync::oneshot;
use tokio::task::JoinHandle;

/// How often the WAL is copied back. At 10,000 writes a second the WAL grows by about
/// 1000 pages (4 MiB) a second, the size SQLite's own default lets it reach.
const EVERY: Duration = Duration::from_millis(500);

pub struct Checkpointer {
    stop: oneshot::Sender<()>,
    task: JoinHandle<()>,
}

impl Checkpointer {
    pub fn start(conn: SqliteConnection) -> Checkpointer {
        let (stop, stopped) = oneshot::channel();
        let task = tokio::spawn(run(conn, stopped));
        Checkpointer { stop, task }
    }

    /// Stops and closes its connection.
    pub async fn stop(self) {
        let _ = self.stop.send(());
        let _ = self.task.await;
    }
}

async fn run(mut conn: SqliteConnection, mut stopped: oneshot::Receiver<()>) {
    let mut tick = tokio::time::interval(EVERY);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            _ = &mut stopped => break,
            _ = tick.tick() => {
                // PASSIVE never waits for a lock: a busy database is simply tried again.
                if let Err(error) = sqlx::query("PRAGMA wal_checkpoint(PASSIVE)")
                    .execute(&mut conn)
                    .await
                {
                    tracing::debug!(%error, "checkpoint deferred");
                }
            }
        }
    }
    let _ = conn.close().await;
}
