//! The SQLite repository: the only code that speaks SQL.
//!
//! Writes go through one writer thread that batches whatever is queued into one transaction
//! (group commit) and acknowledges each request only after that transaction is durable
//! (WAL, synchronous=FULL). Reads use a separate pool of read-only connections, which WAL
//! lets run beside the writer. With a single writer no client ever sees "database is locked".
//! sqlx owns the schema (migrations/) and the reads; the writer uses rusqlite (writer.rs says
//! why).

mod backup;
mod export;
mod fits;
mod idempotency;
mod observations;
mod recommendations;
mod rows;
mod sizes;
mod studies;
mod trials;
mod writer;

use crate::error_code::ErrorCode;
use std::path::Path;
use std::str::FromStr;
use std::sync::Arc;
use std::time::Duration;

use sqlx::sqlite::{
    SqliteConnectOptions, SqliteJournalMode, SqlitePool, SqlitePoolOptions, SqliteSynchronous,
};
use sqlx::{ConnectOptions, Connection, SqliteConnection};
use tokio::task::spawn_blocking;

pub(crate) use crate::trial::LeaseChange;
pub(crate) use crate::trial::ResultIn;
pub(crate) use crate::trial::TrialStatus;
use crate::trial::{Clock, SystemClock};
pub(crate) use backup::backup;
pub use backup::Backup;
pub(crate) use export::{StudyExport, FORMAT as EXPORT_FORMAT, VERSION as EXPORT_VERSION};
pub use idempotency::{Answer, IdemKey, Written};
pub use observations::{Import, ObserveResult};
pub use rows::{ObservationRow, RecommendationRow, StudyRow};
pub(crate) use rows::{StudyStats, TrialRow};
pub(crate) use sizes::Sizes;
pub(crate) use studies::StudyCreated;
pub(crate) use trials::{Handout, NewTrial, TrialFilter};

use writer::Writer;

/// Why a store operation did not happen. Everything but `Unavailable` is the caller's doing.
#[derive(Debug, Clone, thiserror::Error)]
pub enum StoreError {
    #[error("{message}")]
    NotFound { code: ErrorCode, message: String },
    #[error("{message}")]
    Conflict { code: ErrorCode, message: String },
    #[error("{message}")]
    Invalid { code: ErrorCode, message: String },
    /// The database refused: read-only, disk full, I/O error, or the writer has stopped.
    #[error("storage unavailable: {0}")]
    Unavailable(String),
}

impl From<sqlx::Error> for StoreError {
    fn from(error: sqlx::Error) -> Self {
        StoreError::Unavailable(error.to_string())
    }
}

impl From<rusqlite::Error> for StoreError {
    fn from(error: rusqlite::Error) -> Self {
        StoreError::Unavailable(error.to_string())
    }
}

impl From<sqlx::migrate::MigrateError> for StoreError {
    fn from(error: sqlx::migrate::MigrateError) -> Self {
        StoreError::Unavailable(error.to_string())
    }
}

pub type StoreResult<T> = Result<T, StoreError>;

/// A handle to the database; cheap to clone.
#[derive(Clone)]
pub struct Store {
    writer: Writer,
    reads: SqlitePool,
    /// Stamps every stored time and decides which leases have passed.
    clock: Arc<dyn Clock>,
    /// The database file (for backups).
    path: Arc<Path>,
}

const READERS: u32 = 4;

impl Store {
    /// Opens (creating if needed) the database file and migrates it to the current schema.
    pub async fn open(path: &Path) -> StoreResult<Store> {
        Self::open_with_busy_timeout(path, Duration::from_secs(5)).await
    }

    /// As `open`, waiting at most `busy` for a lock another process holds on the file.
    pub async fn open_with_busy_timeout(path: &Path, busy: Duration) -> StoreResult<Store> {
        let options = SqliteConnectOptions::from_str("sqlite:")?
            .filename(path)
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(SqliteSynchronous::Full)
            .foreign_keys(true)
            .busy_timeout(busy)
            .disable_statement_logging();
        let mut conn = SqliteConnection::connect_with(&options).await?;
        sqlx::migrate!("./migrations").run(&mut conn).await?;
        conn.close().await?;
        let file = path.to_owned();
        let conn = spawn_blocking(move || writing_connection(&file, busy))
            .await
            .map_err(|e| StoreError::Unavailable(format!("cannot open the writer: {e}")))??;
        let reads = SqlitePoolOptions::new()
            .max_connections(READERS)
            .connect_with(options.read_only(true))
            .await?;
        Ok(Store {
            writer: Writer::start(conn)?,
            reads,
            clock: Arc::new(SystemClock),
            path: path.into(),
        })
    }

    /// The same database, read and stamped with `clock`'s time.
    pub(crate) fn with_clock(self, clock: Arc<dyn Clock>) -> Store {
        Store { clock, ..self }
    }

    fn now(&self) -> i64 {
        self.clock.now_ms()
    }

    /// Finishes the queued writes, then closes every connection. The writer closes last, so
    /// it checkpoints the WAL into the main file.
    pub(crate) async fn close(&self) {
        self.reads.close().await;
        self.writer.close().await;
    }

    /// Total observations over every study (for /metrics).
    /// Forgets the Idempotency-Key answers past their lifetime.
    pub async fn purge_idempotency(&self) -> StoreResult<u64> {
        let before = self.now() - idempotency::KEEP_MS;
        self.writer
            .run(move |c| idempotency::purge(c, before))
            .await
    }
}

/// The writer's connection: the same durability and integrity as the pool's, and room in the
/// statement cache for every write statement.
fn writing_connection(path: &Path, busy: Duration) -> StoreResult<rusqlite::Connection> {
    let conn = rusqlite::Connection::open(path)?;
    configure(&conn, busy)?;
    Ok(conn)
}

/// Sets what sqlx's options set on the pool's connections, whatever the build's defaults.
fn configure(conn: &rusqlite::Connection, busy: Duration) -> StoreResult<()> {
    conn.busy_timeout(busy)?;
    let mode: String =
        conn.pragma_update_and_check(None, "journal_mode", "WAL", |row| row.get(0))?;
    if !mode.eq_ignore_ascii_case("wal") {
        return Err(StoreError::Unavailable(format!(
            "the database refuses WAL mode (journal_mode = {mode})"
        )));
    }
    conn.pragma_update(None, "synchronous", "FULL")?;
    conn.pragma_update(None, "foreign_keys", "ON")?;
    conn.set_prepared_statement_cache_capacity(64);
    Ok(())
}

impl Store {
    /// Fault injection for tests: runs a PRAGMA on the writing connection, e.g.
    /// `query_only = ON` (a database turned read-only) or `max_page_count = N` (a full disk).
    #[doc(hidden)]
    pub async fn writer_pragma(&self, pragma: &str) -> StoreResult<()> {
        let sql = format!("PRAGMA {pragma}");
        self.writer
            .run(move |c| {
                // Some pragmas answer a row (the new value); it is not needed.
                c.prepare(&sql)?.query([])?.next()?;
                Ok(())
            })
            .await
    }

    /// The database file.
    pub(crate) fn path(&self) -> &Path {
        &self.path
    }

    /// `besd backup` of this database to `out`, while serving: the one backup implementation.
    pub async fn backup(&self, out: &Path) -> StoreResult<Backup> {
        let (db, out) = (self.path.clone(), out.to_owned());
        spawn_blocking(move || backup(&db, &out))
            .await
            .map_err(|e| StoreError::Unavailable(format!("the backup stopped: {e}")))?
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The writer's connection, opened apart from sqlx's, must be durable (synchronous=FULL:
    /// an acknowledged write survives a power cut, not only a killed process), keep foreign
    /// keys (deleting a study removes its history through them) and run in WAL (reads go on
    /// beside it): even on a file and a connection set otherwise.
    #[test]
    fn the_writer_is_durable_and_keeps_foreign_keys() {
        let dir = tempfile::TempDir::new().unwrap();
        let conn = rusqlite::Connection::open(dir.path().join("besd.db")).unwrap();
        conn.execute_batch(
            "PRAGMA journal_mode = DELETE; PRAGMA synchronous = OFF; PRAGMA foreign_keys = OFF;",
        )
        .unwrap();
        let pragmas = |conn: &rusqlite::Connection| -> (i64, i64, String) {
            let get = |name: &str| format!("PRAGMA {name}");
            (
                conn.query_row(&get("synchronous"), [], |r| r.get(0))
                    .unwrap(),
                conn.query_row(&get("foreign_keys"), [], |r| r.get(0))
                    .unwrap(),
                conn.query_row(&get("journal_mode"), [], |r| r.get(0))
                    .unwrap(),
            )
        };
        assert_eq!(pragmas(&conn), (0, 0, "delete".to_string()));
        configure(&conn, Duration::from_secs(1)).unwrap();
        assert_eq!(
            pragmas(&conn),
            (2, 1, "wal".to_string()),
            "synchronous=FULL is 2"
        );
    }
}
