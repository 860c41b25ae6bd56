//! `handfit profiles`.
use super::CliError;

#[derive(Debug, clap::Args)]
pub struct ProfilesArgs {}

pub fn run(_args: ProfilesArgs) -> Result<(), CliError> {
    Err("not built yet".into())
}
