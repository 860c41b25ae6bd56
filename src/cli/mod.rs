//! The commands of the `handfit` binary: `serve` and `profiles`, and with the `tools`
//! feature (on by default) the client and evaluation tools `eval`, `replay`, `load`,
//! `soak` (a long run that watches the server stay flat), `bridge` (a real glove to a
//! server) and `cert` (a certificate to try TLS with).

#[cfg(feature = "tools")]
pub mod bridge;
#[cfg(feature = "tools")]
pub mod cert;
#[cfg(feature = "tools")]
pub mod eval;
#[cfg(feature = "tools")]
pub mod load;
pub mod profiles;
#[cfg(feature = "tools")]
pub mod replay;
pub mod serve;
#[cfg(feature = "tools")]
pub mod soak;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Errors of a command: printed once, with its causes, and exit code 1.
pub type CliError = Box<dyn std::error::Error + Send + Sync>;

#[derive(Debug, Parser)]
#[command(
    name = "handfit",
    version,
    about = "Data-glove calibration and joint-angle estimation server"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the HTTP and WebSocket server.
    Serve(Box<serve::ServeArgs>),
    /// Reproduce the thesis's chapter 4 experiment on simulated people or recordings.
    #[cfg(feature = "tools")]
    Eval(eval::EvalArgs),
    /// Stream a recording (or a simulated user) to a server and print the estimates.
    #[cfg(feature = "tools")]
    Replay(replay::ReplayArgs),
    /// Open many concurrent streaming sessions and report throughput and latency.
    #[cfg(feature = "tools")]
    Load(load::LoadArgs),
    /// Run a realistic mix (sessions, calibrations, erasures, principals) for a long
    /// time and check that the server's memory, open files and database stay flat.
    #[cfg(feature = "tools")]
    Soak(Box<soak::SoakArgs>),
    /// Connect a glove on a serial port to a server: guided calibration, streaming,
    /// OSC for VR apps, JSON lines, force feedback.
    #[cfg(feature = "tools")]
    Bridge(Box<bridge::BridgeArgs>),
    /// Make a CA of its own and a server certificate signed by it, for trying HTTPS
    /// and wss:// on a laptop or a LAN.
    #[cfg(feature = "tools")]
    Cert(cert::CertArgs),
    /// Regenerate the synthetic base persons in `profiles/`.
    Profiles(profiles::ProfilesArgs),
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Serve(args) => runtime().and_then(|rt| rt.block_on(serve::run(*args))),
        #[cfg(feature = "tools")]
        Command::Eval(args) => eval::run(args),
        #[cfg(feature = "tools")]
        Command::Replay(args) => runtime().and_then(|rt| rt.block_on(replay::run(args))),
        #[cfg(feature = "tools")]
        Command::Load(args) => runtime().and_then(|rt| rt.block_on(load::run(args))),
        #[cfg(feature = "tools")]
        Command::Soak(args) => runtime().and_then(|rt| rt.block_on(soak::run(*args))),
        #[cfg(feature = "tools")]
        Command::Bridge(args) => runtime().and_then(|rt| rt.block_on(bridge::run(*args))),
        #[cfg(feature = "tools")]
        Command::Cert(args) => cert::run(args),
        Command::Profiles(args) => profiles::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!(
                "error: {}",
                crate::error_chain::chain_with(e.as_ref(), "\n  caused by: ")
            );
            ExitCode::FAILURE
        }
    }
}

fn runtime() -> Result<tokio::runtime::Runtime, CliError> {
    Ok(tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?)
}
