//! `handfit serve`.
use super::CliError;

#[derive(Debug, clap::Args)]
pub struct ServeArgs {}

pub async fn run(_args: ServeArgs) -> Result<(), CliError> {
    Err("not built yet".into())
}
