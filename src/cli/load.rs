//! `handfit load`.
use super::CliError;

#[derive(Debug, clap::Args)]
pub struct LoadArgs {}

pub async fn run(_args: LoadArgs) -> Result<(), CliError> {
    Err("not built yet".into())
}
