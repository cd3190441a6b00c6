//! Online backup: a consistent copy of a database that a server may be writing to.
//!
//! `VACUUM INTO` runs inside one read transaction, and in WAL mode a reader sees the last
//! commit before it began and never waits for the writer: the copy holds every observation
//! acknowledged before the backup started (an acknowledgement follows its commit) and
//! nothing half-written. The copy is compacted and is an ordinary database file; restoring is
//! starting a server on it.

use std::path::Path;
use std::time::Duration;

use rusqlite::{Connection, OpenFlags};

use super::StoreError;
use crate::error_code::ErrorCode;

/// What a backup wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Backup {
    pub(crate) bytes: u64,
    pub(crate) studies: i64,
    pub(crate) observations: i64,
}

/// Copies `db` to `out` (which must not exist yet) and checks the copy with
/// `PRAGMA integrity_check`.
pub(crate) fn backup(db: &Path, out: &Path) -> Result<Backup, StoreError> {
    if out.exists() {
        return Err(StoreError::Conflict {
            code: ErrorCode::BackupExists,
            message: format!(
                "{} exists already: a backup never overwrites",
                out.display()
            ),
        });
    }
    let out_text = out.to_str().ok_or_else(|| StoreError::Invalid {
        code: ErrorCode::InvalidRequest,
        message: format!("{} is not valid UTF-8", out.display()),
    })?;
    // Read-write only because SQLite wants it for VACUUM; nothing is written to `db`.
    let source = Connection::open_with_flags(db, OpenFlags::SQLITE_OPEN_READ_WRITE)?;
    source.busy_timeout(Duration::from_secs(10))?;
    source.execute("VACUUM INTO ?1", [out_text])?;
    drop(source);

    let copy = Connection::open_with_flags(out, OpenFlags::SQLITE_OPEN_READ_ONLY)?;
    let verdict: String = copy.query_row("PRAGMA integrity_check", [], |r| r.get(0))?;
    if verdict != "ok" {
        return Err(StoreError::Unavailable(format!(
            "the copy in {} fails its integrity check: {verdict}",
            out.display()
        )));
    }
    let count = |table: &str| -> Result<i64, StoreError> {
        Ok(copy.query_row(&format!("SELECT count(*) FROM {table}"), [], |r| r.get(0))?)
    };
    Ok(Backup {
        bytes: std::fs::metadata(out)
            .map_err(|e| StoreError::Unavailable(e.to_string()))?
            .len(),
        studies: count("studies")?,
        observations: count("observations")?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn copies_a_database_and_never_overwrites() {
        let dir = tempfile::tempdir().unwrap();
        let db = dir.path().join("live.db");
        let live = Connection::open(&db).unwrap();
        live.execute_batch(
            "PRAGMA journal_mode = WAL;
             CREATE TABLE studies (id INTEGER PRIMARY KEY);
             CREATE TABLE observations (id INTEGER PRIMARY KEY, y REAL);
             INSERT INTO studies VALUES (1);
             INSERT INTO observations (y) VALUES (0.5), (0.25), (0.125);",
        )
        .unwrap();
        // An open transaction the copy must not see.
        live.execute_batch("BEGIN; INSERT INTO observations (y) VALUES (9.0);")
            .unwrap();
        let out = dir.path().join("copy.db");
        let b = backup(&db, &out).unwrap();
        assert_eq!((b.studies, b.observations), (1, 3));
        assert_eq!(b.bytes, std::fs::metadata(&out).unwrap().len());
        let copy = Connection::open(&out).unwrap();
        let sum: f64 = copy
            .query_row("SELECT sum(y) FROM observations", [], |r| r.get(0))
            .unwrap();
        assert_eq!(sum, 0.875);
        assert!(matches!(
            backup(&db, &out),
            Err(StoreError::Conflict {
                code: ErrorCode::BackupExists,
                ..
            })
        ));
    }
}
