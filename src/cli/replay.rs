//! `handfit replay`.
use super::CliError;

#[derive(Debug, clap::Args)]
pub struct ReplayArgs {}

pub async fn run(_args: ReplayArgs) -> Result<(), CliError> {
    Err("not built yet".into())
}
