//! `handfit eval`.
use super::CliError;

#[derive(Debug, clap::Args)]
pub struct EvalArgs {}

pub fn run(_args: EvalArgs) -> Result<(), CliError> {
    Err("not built yet".into())
}
