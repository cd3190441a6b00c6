//! `besd openapi`: prints the OpenAPI document the server serves at /openapi.yaml.

use super::CliError;

pub(crate) fn run() -> Result<(), CliError> {
    print!("{}", crate::server::openapi::yaml());
    Ok(())
}
