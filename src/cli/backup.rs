//! `besd backup`: a consistent copy of a database while its server keeps writing
//! (`store::backup` says how). Restoring is starting `besd serve --db` on the copy.

use std::path::PathBuf;

use clap::Args;

use super::CliError;
use crate::store::{self, StoreError};

#[derive(Debug, Args)]
pub(crate) struct BackupArgs {
    /// The database to copy (a running server may be using it).
    #[arg(long, default_value = "besd.db")]
    db: PathBuf,
    /// Where to write the copy; must not exist yet.
    #[arg(long)]
    out: PathBuf,
}

pub(crate) fn run(args: BackupArgs) -> Result<(), CliError> {
    if !args.db.exists() {
        return Err(CliError::usage(format!(
            "--db {}: no such file",
            args.db.display()
        )));
    }
    match store::backup(&args.db, &args.out) {
        Ok(b) => {
            println!(
                "wrote {} ({} bytes, integrity ok): {} studies, {} observations",
                args.out.display(),
                b.bytes,
                b.studies,
                b.observations
            );
            Ok(())
        }
        Err(StoreError::Invalid { message, .. } | StoreError::Conflict { message, .. }) => {
            Err(CliError::usage(message))
        }
        Err(e) => Err(anyhow::anyhow!("backup of {} failed: {e}", args.db.display()).into()),
    }
}
