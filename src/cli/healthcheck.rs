//! `besd healthcheck`: exits 0 when the server's /healthz answers 200 (for the Docker
//! HEALTHCHECK, where the slim image has no curl). A bare HTTP/1.0 request over TCP is
//! all it takes.

use std::io::{Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

use anyhow::{anyhow, Context};
use clap::Args;

use super::CliError;

#[derive(Debug, Args)]
pub(crate) struct HealthcheckArgs {
    /// Address of the server.
    #[arg(long, env = "BESD_HEALTHCHECK_ADDR", default_value = "127.0.0.1:8080")]
    pub(crate) addr: String,
}

const TIMEOUT: Duration = Duration::from_secs(3);

pub(crate) fn run(args: HealthcheckArgs) -> Result<(), CliError> {
    let addr = args
        .addr
        .to_socket_addrs()
        .map_err(|e| CliError::usage(format!("--addr {}: {e}", args.addr)))?
        .next()
        .ok_or_else(|| CliError::usage(format!("--addr {} resolves to nothing", args.addr)))?;
    let mut stream = TcpStream::connect_timeout(&addr, TIMEOUT)
        .with_context(|| format!("cannot connect to {addr}"))?;
    stream.set_read_timeout(Some(TIMEOUT)).context("socket")?;
    stream.set_write_timeout(Some(TIMEOUT)).context("socket")?;
    write!(stream, "GET /healthz HTTP/1.0\r\nHost: {addr}\r\n\r\n").context("cannot send")?;
    let mut head = [0u8; 64];
    let n = stream.read(&mut head).context("no answer")?;
    let status_line = String::from_utf8_lossy(&head[..n]);
    let status = status_line.split_whitespace().nth(1).unwrap_or("");
    if status != "200" {
        let first = status_line.lines().next().unwrap_or("");
        return Err(anyhow!("{addr}/healthz answered {first:?}").into());
    }
    println!("ok");
    Ok(())
}
