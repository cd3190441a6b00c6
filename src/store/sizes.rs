//! What the database holds, for `/metrics`: its size and every study's rows by table, so an
//! operator sees what grows.

use super::{Store, StoreResult};

/// One study's rows in each table that grows with it.
#[derive(Debug, Clone, PartialEq, Eq, sqlx::FromRow)]
pub(crate) struct StudyRows {
    pub(crate) study: String,
    pub(crate) trials: i64,
    pub(crate) observations: i64,
    pub(crate) fits: i64,
    pub(crate) recommendations: i64,
}

/// The database file's pages in bytes (the write-ahead log not included) and every study's rows.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Sizes {
    pub(crate) database_bytes: i64,
    pub(crate) studies: Vec<StudyRows>,
}

impl Store {
    pub(crate) async fn sizes(&self) -> StoreResult<Sizes> {
        let database_bytes = sqlx::query_scalar(
            "SELECT page_count * page_size FROM pragma_page_count(), pragma_page_size()",
        )
        .fetch_one(&self.reads)
        .await?;
        // Each count walks its table's (study_id, id) index.
        let studies = sqlx::query_as(
            "SELECT s.name AS study,
                    (SELECT COUNT(*) FROM trials t WHERE t.study_id = s.id) AS trials,
                    (SELECT COUNT(*) FROM observations o WHERE o.study_id = s.id) AS observations,
                    (SELECT COUNT(*) FROM fits f WHERE f.study_id = s.id) AS fits,
                    (SELECT COUNT(*) FROM recommendations r WHERE r.study_id = s.id)
                        AS recommendations
             FROM studies s ORDER BY s.name",
        )
        .fetch_all(&self.reads)
        .await?;
        Ok(Sizes {
            database_bytes,
            studies,
        })
    }
}
