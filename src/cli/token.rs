//! `besd token hash`: the line for a token in `tokens.toml` (`server::tokens` says why the
//! file holds SHA-256 digests). Reading the token from stdin keeps it out of the shell history
//! and the process list.

use std::io::Read;

use clap::{Args, Subcommand};

use super::CliError;
use crate::server::tokens::hash_hex;

#[derive(Debug, Args)]
pub(crate) struct TokenArgs {
    #[command(subcommand)]
    command: TokenCommand,
}

#[derive(Debug, Subcommand)]
enum TokenCommand {
    /// Print the SHA-256 of a token (from the argument, or stdin without it) for tokens.toml.
    Hash {
        /// The token; read from stdin when left out (one trailing newline is dropped).
        token: Option<String>,
    },
}

pub(crate) fn run(args: TokenArgs) -> Result<(), CliError> {
    let TokenCommand::Hash { token } = args.command;
    let token = match token {
        Some(token) => token,
        None => {
            let mut text = String::new();
            std::io::stdin()
                .read_to_string(&mut text)
                .map_err(|e| CliError::usage(format!("cannot read the token from stdin: {e}")))?;
            let line = text.strip_suffix('\n').unwrap_or(&text);
            line.strip_suffix('\r').unwrap_or(line).to_string()
        }
    };
    if token.is_empty() {
        return Err(CliError::usage("the token must not be empty"));
    }
    println!("{}", hash_hex(&token));
    Ok(())
}
