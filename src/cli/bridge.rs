//! `handfit bridge`: the command line of [`crate::bridge`], which connects a glove on a
//! serial port to a server (calibration, streaming, OSC, JSON, force feedback). Thin:
//! the flags become a [`BridgeConfig`]; docs/gloves.md describes every one.
use super::CliError;
use crate::bridge::calibrate::PoseSettings;
use crate::bridge::enroll::EnrollSettings;
use crate::bridge::outputs::{self, OscSettings};
use crate::bridge::serial::PortSettings;
use crate::bridge::{self, BridgeConfig, state_file};
use crate::client::Endpoint;
use crate::estimation::EstimatorKind;
use crate::estimation::hand_joints::Handedness;
use crate::glove::GloveConfig;
use crate::store::CalibrationMode;
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct BridgeArgs {
    /// The glove's serial port: /dev/ttyUSB0, /dev/ttyACM0, /dev/rfcomm0, or the udev
    /// rule's /dev/handfit-glove.
    pub port: PathBuf,
    /// The server, `ws://HOST:PORT` or `http://HOST:PORT` (`wss://` or `https://` for
    /// one with TLS).
    #[arg(long, default_value = "ws://127.0.0.1:8080")]
    pub url: String,
    /// A client token (needed when the server sets HANDFIT_CLIENT_TOKENS).
    #[arg(long, env = "HANDFIT_CLIENT_TOKEN")]
    pub token: Option<String>,
    /// For an https:// or wss:// server: a PEM file of CA certificates (or the
    /// server's self-signed certificate) to trust besides the built-in Mozilla roots.
    #[arg(long, env = "HANDFIT_CA_FILE", value_name = "FILE")]
    pub ca_file: Option<PathBuf>,
    /// The port's speed; 8 data bits, no parity, 1 stop bit.
    #[arg(long, default_value_t = 115_200)]
    pub baud: u32,
    /// Leave DTR low when opening the port (Linux raises it briefly on open anyway).
    #[arg(long)]
    pub no_dtr: bool,
    /// The largest value the firmware sends: 4095 for ESP32 boards, 1023 for AVR ones.
    #[arg(long, default_value_t = 4095, value_parser = clap::value_parser!(u32).range(1..=4095))]
    pub analog_max: u32,
    /// Who the calibration is for; by default the state file's user, else the login name.
    #[arg(long)]
    pub user: Option<String>,
    /// How the server calibrates: blend, enrolled (blend with one trial of each
    /// representative motion, recorded after the poses), personalized, adaptive, or
    /// fixed (one base person, given by --base-person); by default the state file's
    /// mode, else the server's default (blend).
    #[arg(long, value_enum)]
    pub mode: Option<Mode>,
    /// After the poses, record one trial of each representative motion and enroll
    /// them: into a new calibration (mode enrolled), or into the state file's one in
    /// place.
    #[arg(long)]
    pub enroll: bool,
    /// Frames each motion is recorded for when no one presses Enter (180: about two
    /// seconds at 90 Hz).
    #[arg(long, default_value_t = 180, value_parser = clap::value_parser!(u32).range(10..=10_000))]
    pub enroll_frames: u32,
    /// The base person of `--mode fixed`.
    #[arg(long)]
    pub base_person: Option<String>,
    /// `likelihood`, `euclidean`, `correlation` or `adaptive`; by default the
    /// calibration's own.
    #[arg(long, value_parser = super::replay::parse_estimator)]
    pub estimator: Option<EstimatorKind>,
    /// Which hand wears the glove (the joints' mirror image and the OSC names).
    #[arg(long, value_enum, default_value_t = Hand::Right)]
    pub hand: Hand,
    /// Ask the server for the hand's joints in these layouts too (comma-separated);
    /// they appear in the JSON lines.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub joints: Vec<Layout>,
    /// Where the calibration is remembered; default
    /// $XDG_STATE_HOME/handfit/bridge.json, else ~/.local/state/handfit/bridge.json.
    #[arg(long)]
    pub state_file: Option<PathBuf>,
    /// Walk through the calibration poses again even if the state file has one.
    #[arg(long)]
    pub recalibrate: bool,
    /// Frames each calibration pose is held still for (90: about a second).
    #[arg(long, default_value_t = 90, value_parser = clap::value_parser!(u32).range(2..=10_000))]
    pub pose_frames: u32,
    /// How far a finger may wander (raw units, largest minus smallest) while a pose is
    /// held; default 3% of --analog-max.
    #[arg(long)]
    pub hold_spread: Option<f64>,
    /// Take each pose as soon as it is held still, without asking for Enter (also
    /// when standard input is not a terminal).
    #[arg(long)]
    pub yes: bool,
    /// Send the angles as OSC over UDP to HOST:PORT (VRChat: 127.0.0.1:9000).
    #[arg(long)]
    pub osc: Option<String>,
    /// The OSC address prefix.
    #[arg(long, default_value = "/avatar/parameters/")]
    pub osc_prefix: String,
    /// Hand poses sent over OSC per second at most; 0 sends every answer.
    #[arg(long, default_value_t = 30.0)]
    pub osc_rate: f64,
    /// Print every answer as a JSON line on standard output.
    #[arg(long)]
    pub json: bool,
    /// Force-feedback pass-through: listen for UDP datagrams `A..B..C..D..E..` on PORT
    /// (127.0.0.1) or HOST:PORT and write each to the glove as its next answer line.
    #[arg(long)]
    pub ffb: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    Blend,
    Enrolled,
    Personalized,
    Adaptive,
    Fixed,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Hand {
    Left,
    Right,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Layout {
    Openxr,
    Webxr,
    Unity,
}

impl Layout {
    fn name(self) -> &'static str {
        match self {
            Layout::Openxr => "openxr",
            Layout::Webxr => "webxr",
            Layout::Unity => "unity",
        }
    }
}

/// The library's configuration from the flags.
pub fn config(args: BridgeArgs) -> Result<BridgeConfig, CliError> {
    let server = Endpoint::parse(&args.url, args.token)?.with_ca_file(args.ca_file.as_deref())?;
    let mode = match (args.mode, args.base_person) {
        (Some(Mode::Fixed), Some(id)) => Some(CalibrationMode::Fixed(id)),
        (Some(Mode::Fixed), None) => return Err("--mode fixed needs --base-person ID".into()),
        (_, Some(_)) => return Err("--base-person goes with --mode fixed".into()),
        (Some(Mode::Personalized), None) => Some(CalibrationMode::Personalized),
        (Some(Mode::Adaptive), None) => Some(CalibrationMode::Adaptive),
        (Some(Mode::Blend), None) => Some(CalibrationMode::Blend),
        (Some(Mode::Enrolled), None) => Some(CalibrationMode::Enrolled),
        (None, None) => None,
    };
    // An enrollment makes an enrolled calibration, whatever it was made in before.
    if args.enroll && !matches!(mode, None | Some(CalibrationMode::Enrolled)) {
        return Err(
            "--enroll makes the calibration enrolled: give no --mode, or --mode enrolled".into(),
        );
    }
    let mut pose = PoseSettings::for_scale(args.analog_max, args.pose_frames as usize);
    if let Some(spread) = args.hold_spread {
        if !(spread.is_finite() && spread > 0.0) {
            return Err(format!("--hold-spread {spread} is not a positive number").into());
        }
        pose.max_spread = spread;
    }
    if !(args.osc_rate.is_finite() && args.osc_rate >= 0.0) {
        return Err(format!(
            "--osc-rate {} is not a rate (Hz; 0: no limit)",
            args.osc_rate
        )
        .into());
    }
    let state_file = match args.state_file {
        Some(p) => p,
        None => state_file::default_path()?,
    };
    let ffb = args.ffb.as_deref().map(outputs::ffb_addr).transpose()?;
    let glove = GloveConfig {
        analog_max: args.analog_max,
        ..GloveConfig::default()
    };
    Ok(BridgeConfig {
        port: PortSettings {
            path: args.port,
            baud: args.baud,
            dtr: !args.no_dtr,
        },
        glove,
        server,
        user: args.user,
        mode,
        estimator: args.estimator,
        hand: match args.hand {
            Hand::Left => Handedness::Left,
            Hand::Right => Handedness::Right,
        },
        joints: args.joints.iter().map(|l| l.name().to_string()).collect(),
        state_file,
        recalibrate: args.recalibrate,
        pose,
        enroll: args.enroll,
        enrollment: EnrollSettings::for_scale(args.analog_max, args.enroll_frames as usize),
        attended: !args.yes && std::io::stdin().is_terminal(),
        osc: args.osc.map(|target| OscSettings {
            target,
            prefix: args.osc_prefix,
            rate_hz: args.osc_rate,
        }),
        json: args
            .json
            .then(|| Box::new(std::io::stdout()) as Box<dyn std::io::Write + Send>),
        ffb,
        events: None,
        progress: true,
    })
}

pub async fn run(args: BridgeArgs) -> Result<(), CliError> {
    let config = config(args)?;
    bridge::run(config, crate::app::shutdown_signal()).await?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        args: BridgeArgs,
    }

    fn parse(args: &[&str]) -> Result<BridgeConfig, String> {
        let cli = Cli::try_parse_from(
            [
                &["bridge", "/dev/ttyUSB0", "--state-file", "/tmp/x.json"],
                args,
            ]
            .concat(),
        )
        .map_err(|e| e.to_string())?;
        config(cli.args).map_err(|e| e.to_string())
    }

    #[test]
    fn flags_become_the_configuration() {
        let c = parse(&[
            "--mode",
            "fixed",
            "--base-person",
            "b1",
            "--joints",
            "openxr,unity",
            "--hand",
            "left",
            "--ffb",
            "9100",
            "--analog-max",
            "1023",
            "--no-dtr",
            "--yes",
        ])
        .unwrap();
        assert_eq!(c.mode, Some(CalibrationMode::Fixed("b1".into())));
        assert_eq!(c.joints, ["openxr", "unity"]);
        assert_eq!(c.ffb, Some("127.0.0.1:9100".parse().unwrap()));
        assert_eq!(c.glove.analog_max, 1023);
        assert!(!c.port.dtr && !c.attended);
        assert!((c.pose.max_spread - 0.03 * 1023.0).abs() < 1e-9);
        let c = parse(&[]).unwrap();
        assert_eq!((c.mode, c.port.baud, c.port.dtr), (None, 115_200, true));
        assert!(!c.enroll);
        assert_eq!(c.enrollment.frames, 180);
        let c = parse(&["--mode", "blend"]).unwrap();
        assert_eq!(c.mode, Some(CalibrationMode::Blend));
        let c = parse(&["--mode", "enrolled", "--enroll-frames", "120"]).unwrap();
        assert_eq!((c.mode, c.enroll), (Some(CalibrationMode::Enrolled), false));
        assert_eq!(c.enrollment.frames, 120);
        let c = parse(&["--enroll", "--analog-max", "1023"]).unwrap();
        assert_eq!((c.mode, c.enroll), (None, true));
        assert!((c.enrollment.closed - 0.1 * 1023.0).abs() < 1e-9);
    }

    #[test]
    fn bad_combinations_are_refused() {
        assert!(
            parse(&["--mode", "fixed"])
                .unwrap_err()
                .contains("base-person")
        );
        assert!(
            parse(&["--base-person", "b"])
                .unwrap_err()
                .contains("--mode fixed")
        );
        assert!(parse(&["--analog-max", "65535"]).is_err());
        assert!(
            parse(&["--osc-rate=-1"])
                .unwrap_err()
                .contains("--osc-rate")
        );
        assert!(parse(&["--estimator", "object_shape"]).is_err());
        assert!(
            parse(&["--enroll", "--mode", "personalized"])
                .unwrap_err()
                .contains("--enroll")
        );
        assert!(parse(&["--enroll-frames", "5"]).is_err());
    }
}
