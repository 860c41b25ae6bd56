//! `handfit bridge`: connects a real glove (LucidGloves/OpenGloves serial encoding,
//! parsed by [`crate::glove`]) to a server. It reads the glove's serial port, walks the
//! user through the calibration poses and calibrates on the server (or reuses the
//! calibration of its state file), streams the raw frames over the WebSocket, and
//! passes the answers on: OSC for VR apps, JSON lines, and force feedback back to the
//! glove. The port and the server may both go away and come back; the bridge waits for
//! each and goes on, losing only the frames of the outage. Built with the `tools`
//! feature.
//!
//! The library entry point is [`run`]; tests drive it in-process with a fake glove on a
//! pseudo-terminal and follow it through [`Event`]s.
//!
//! Layout: [`serial`] (the port and its reader thread), [`calibrate`] (the poses),
//! [`enroll`] (the representative motions' trials of `--enroll`),
//! `stream` (one session's protocol), [`outputs`] (OSC, JSON, force feedback),
//! [`state_file`] (what the next start reuses), `report` (what people read).
pub mod calibrate;
pub mod enroll;
pub mod outputs;
mod report;
pub mod serial;
pub mod state_file;
mod stream;

use crate::client::reconnect::{self, Interruption};
use crate::client::{ClientError, Endpoint};
use crate::estimation::hand_joints::Handedness;
use crate::estimation::{EstimatorKind, JointAngles};
use crate::glove::{GloveConfig, GloveFrame, RecalibrationWatch};
use crate::store::CalibrationMode;
use calibrate::{Captured, Pose, PoseFlow, PoseSettings, Retry, Step};
use enroll::{EnrollFlow, EnrollSettings, EnrollStep, TrialRetry};
use futures_util::StreamExt;
use outputs::{FfbIn, JsonOut, OscOut, OscSettings};
use report::{Reporter, worth_saying};
use serde::Serialize;
use serial::{FfbSlot, PortError, PortSettings, SerialCounters, SerialEvent, SerialLink};
use state_file::{StateFileError, StateRecord};
use std::future::Future;
use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::pin::Pin;
use std::sync::Arc;
use std::time::{Duration, Instant};
use stream::{Answered, Session, StreamSettings};
use tokio::sync::mpsc;
use tokio_tungstenite::tungstenite::Message;

/// Frames the reader thread may queue for the async side (about 3 s at 90 Hz); one
/// more is dropped and counted.
pub const FRAME_QUEUE: usize = 256;
/// One `reopen` of the server's session tries this long before the bridge says it is
/// still trying (and tries again: a bridge waits for its server indefinitely).
const RECONNECT_ROUND: Duration = Duration::from_secs(30);
/// Time limit of one REST request.
const REQUEST_TIMEOUT: Duration = Duration::from_secs(30);

/// Everything [`run`] needs.
pub struct BridgeConfig {
    pub port: PortSettings,
    pub glove: GloveConfig,
    pub server: Endpoint,
    /// Who the calibration is for; `None`: the state file's user when it is reused,
    /// else the login name.
    pub user: Option<String>,
    /// `None`: whatever mode the state file's calibration has, else the server's
    /// default (`blend`).
    pub mode: Option<CalibrationMode>,
    /// `--enroll`: the representative motions are recorded after the poses and sent
    /// with a new calibration (mode `enrolled`), or added to the state file's
    /// calibration in place. `--mode enrolled` records them for a new calibration only.
    pub enroll: bool,
    /// How trials are recorded (`--enroll-frames` and the glove's scale).
    pub enrollment: EnrollSettings,
    pub estimator: Option<EstimatorKind>,
    pub hand: Handedness,
    /// Joint layouts to ask the server for (`openxr`, `webxr`, `unity`).
    pub joints: Vec<String>,
    pub state_file: PathBuf,
    pub recalibrate: bool,
    pub pose: PoseSettings,
    /// Poses start on Enter (standard input a terminal, no `--yes`).
    pub attended: bool,
    pub osc: Option<OscSettings>,
    pub json: Option<Box<dyn Write + Send>>,
    pub ffb: Option<SocketAddr>,
    /// Where the [`Event`]s go besides standard error.
    pub events: Option<mpsc::UnboundedSender<Event>>,
    /// Draw progress bars (they are drawn only when standard error is a terminal).
    pub progress: bool,
}

impl std::fmt::Debug for BridgeConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BridgeConfig")
            .field("port", &self.port)
            .field("glove", &self.glove)
            .field("server", &self.server.http)
            .field("user", &self.user)
            .field("mode", &self.mode)
            .field("estimator", &self.estimator)
            .field("hand", &self.hand)
            .field("joints", &self.joints)
            .field("state_file", &self.state_file)
            .field("recalibrate", &self.recalibrate)
            .field("pose", &self.pose)
            .field("enroll", &self.enroll)
            .field("enrollment", &self.enrollment)
            .field("attended", &self.attended)
            .field("osc", &self.osc)
            .field("json", &self.json.is_some())
            .field("ffb", &self.ffb)
            .field("events", &self.events.is_some())
            .field("progress", &self.progress)
            .finish()
    }
}

/// What the bridge went through, as it happened. Those marked "chatty" come once per
/// frame, and only when a caller takes events.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    PortOpened {
        path: String,
    },
    PortLost {
        error: String,
    },
    PortWaiting {
        attempts: u32,
        error: String,
    },
    PortReopened {
        attempts: u32,
    },
    BadLine {
        count: u64,
        error: String,
    },
    UnknownKeys {
        lines: u64,
        total: u64,
    },
    OverMax {
        lines: u64,
        total: u64,
        analog_max: u32,
    },
    FellBehind {
        dropped: u64,
    },
    Recalibration {
        fingers: u8,
        message: String,
    },
    FfbListening {
        addr: SocketAddr,
    },
    /// Chatty: a force-feedback datagram taken; its values are the next answer line.
    FfbReceived {
        values: [u16; 5],
    },
    FfbRefused {
        count: u64,
        error: String,
    },
    OscTarget {
        addr: SocketAddr,
    },
    Reusing {
        calibration: String,
        hand_size_cm: f64,
    },
    Recalibrating {
        reason: String,
    },
    CalibrationStarted {
        attended: bool,
        frames: usize,
    },
    PoseStarted {
        pose: Pose,
        attended: bool,
    },
    PoseRetry {
        retry: Retry,
        attended: bool,
    },
    PoseTaken {
        pose: Pose,
        mean: [f64; 5],
    },
    Calibrated {
        calibration: String,
        hand_size_cm: f64,
        state_file: String,
    },
    /// The guided enrollment starts: one trial of each of `motions`, in order;
    /// unattended, each recorded for `frames` frames.
    EnrollmentStarted {
        motions: Vec<String>,
        attended: bool,
        frames: usize,
    },
    MotionStarted {
        motion: String,
        attended: bool,
    },
    /// The motion is recorded again: why.
    MotionRetry {
        retry: TrialRetry,
        attended: bool,
    },
    /// A trial of `motion` was kept, `frames` frames long.
    MotionRecorded {
        motion: String,
        frames: usize,
    },
    /// The state file's calibration took `trials` more trials (in place).
    Enrolled {
        calibration: String,
        trials: usize,
    },
    /// A session is open and has answered its config (`session` counts from 0);
    /// `contract`: the server speaks the hand-joints contract, so frames carry the
    /// glove's splay when it sends any, and joints can be asked for.
    Streaming {
        session: usize,
        contract: bool,
    },
    /// Chatty: frame `seq` went to the server.
    Sent {
        seq: u64,
    },
    /// Chatty: the server's angles for frame `seq`.
    Answered {
        seq: u64,
    },
    Refused {
        count: u64,
        seq: u64,
        detail: String,
    },
    /// Chatty: frame `seq`'s pose went out as `datagrams` OSC datagrams.
    OscSent {
        seq: u64,
        datagrams: usize,
    },
    ServerLost {
        description: String,
    },
    ServerWaiting {
        seconds: f64,
        error: String,
    },
}

/// Why the bridge stopped before it was asked to.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error(transparent)]
    Port(#[from] PortError),
    #[error(transparent)]
    StateFile(#[from] StateFileError),
    #[error(transparent)]
    Client(#[from] ClientError),
    #[error("{what}: {detail}")]
    Output { what: String, detail: String },
    #[error(
        "calibration {id} is no longer on the server ({detail}); start the bridge with --recalibrate"
    )]
    CalibrationGone { id: String, detail: String },
    #[error(
        "the server does not send hand joints (--joints): it refused the request for them ({detail}); \
         it needs a version with the hand-joints API"
    )]
    NoJoints { detail: String },
    #[error(
        "the server refused the enrollment: {detail}; start the bridge again with --enroll \
         and perform that motion from the open hand to its completion"
    )]
    EnrollmentRefused { detail: String },
    #[error("no representative motions to enroll: {what}")]
    NoMotions { what: String },
    #[error("the server refused the estimator: {detail}")]
    Estimator { detail: String },
    #[error("the server broke the streaming protocol: {0}")]
    Protocol(String),
    #[error("the glove's reader thread stopped unexpectedly")]
    ReaderGone,
}

/// The run, summed up (also written to standard error at exit).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// The calibration streamed to, when one was reached.
    pub calibration: Option<String>,
    /// Lines the glove sent, frames among them, bad ones.
    pub lines: u64,
    pub frames: u64,
    pub bad_lines: u64,
    pub unknown_keys: u64,
    pub over_max: u64,
    /// Frames dropped because the bridge fell behind the glove.
    pub dropped: u64,
    /// Answer lines written to the glove, those that could not be, those with force
    /// feedback.
    pub answers: u64,
    pub answers_failed: u64,
    pub ffb_answers: u64,
    pub port_losses: u64,
    pub port_reopens: u64,
    /// Frames sent to the server, answered with angles, refused.
    pub streamed: u64,
    pub answered: u64,
    pub refused: u64,
    /// Frames not streamed: read while calibrating or while no session was open.
    pub not_streamed: u64,
    pub sessions: usize,
    pub interruptions: Vec<Interruption>,
    pub reconnects: reconnect::Summary,
    pub osc_poses: u64,
    pub osc_datagrams: u64,
    pub osc_dropped: u64,
    pub osc_skipped_by_rate: u64,
    pub json_lines: u64,
    pub ffb_received: u64,
    pub ffb_refused: u64,
    pub recalibration_notices: u64,
    /// Whether frames carried splay (the glove sent it and the server took it).
    pub splay_sent: bool,
}

impl Summary {
    /// Lines for people.
    pub fn describe(&self) -> String {
        let mut out = format!(
            "bridge stopped: {} lines from the glove ({} frames, {} bad, {} unknown keys skipped, \
             {} values past the maximum), {} answered back ({} with force feedback, {} not written), \
             {} dropped; the port went away {} times and came back {}",
            self.lines,
            self.frames,
            self.bad_lines,
            self.unknown_keys,
            self.over_max,
            self.answers,
            self.ffb_answers,
            self.answers_failed,
            self.dropped,
            self.port_losses,
            self.port_reopens,
        );
        out.push_str(&format!(
            "\n  streamed {} frames to calibration {}: {} answered, {} refused; {} not streamed \
             (calibrating or no session)",
            self.streamed,
            self.calibration.as_deref().unwrap_or("-"),
            self.answered,
            self.refused,
            self.not_streamed,
        ));
        if !self.interruptions.is_empty() {
            out.push_str(&format!("\n  {}", self.reconnects.describe()));
        }
        out.push_str(&format!(
            "\n  outputs: {} OSC poses ({} datagrams, {} dropped, {} held back by the rate), \
             {} JSON lines, {} force-feedback datagrams ({} refused)",
            self.osc_poses,
            self.osc_datagrams,
            self.osc_dropped,
            self.osc_skipped_by_rate,
            self.json_lines,
            self.ffb_received,
            self.ffb_refused,
        ));
        out
    }
}

/// Runs the bridge until `shutdown` resolves (or an error it cannot go on from).
pub async fn run(
    config: BridgeConfig,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<Summary, BridgeError> {
    let mut shutdown: Shutdown<'_> = std::pin::pin!(shutdown);
    let mut bridge = Bridge::open(config).await?;
    let result = bridge.run(&mut shutdown).await;
    bridge.finish(result)
}

/// What the async side takes from the glove and the terminal.
enum Input {
    Frame(Box<GloveFrame>, Instant),
    Enter,
    /// Standard input was closed: no Enter will come.
    StdinClosed,
    Stop,
}

type Shutdown<'a> = Pin<&'a mut (dyn Future<Output = ()> + Send)>;

struct Bridge {
    start: Instant,
    server: Endpoint,
    http: reqwest::Client,
    user: Option<String>,
    mode: Option<CalibrationMode>,
    analog_max: u32,
    glove: GloveConfig,
    state_file: PathBuf,
    recalibrate: bool,
    pose: PoseSettings,
    enroll: bool,
    enrollment: EnrollSettings,
    attended: bool,
    stream: StreamSettings,
    report: Reporter,
    rx: mpsc::Receiver<SerialEvent>,
    link: Option<SerialLink>,
    counters: Arc<SerialCounters>,
    ffb: Option<FfbIn>,
    enter: Option<mpsc::UnboundedReceiver<()>>,
    watch: RecalibrationWatch,
    osc: Option<OscOut>,
    json: Option<JsonOut>,
    stopped: bool,
    // counts of the async side
    calibration: Option<String>,
    bad_lines_seen: u64,
    unknown_lines: u64,
    over_max_lines: u64,
    dropped_said: u64,
    ffb_refused_seen: u64,
    refused: u64,
    streamed: u64,
    answered: u64,
    not_streamed: u64,
    sessions: usize,
    interruptions: Vec<Interruption>,
    recalibration_notices: u64,
    splay_sent: bool,
}

impl Bridge {
    async fn open(config: BridgeConfig) -> Result<Bridge, BridgeError> {
        let start = Instant::now();
        let mut report = Reporter::new(config.events, config.progress);
        if !(1..=4095).contains(&config.glove.analog_max) {
            return Err(BridgeError::Output {
                what: format!("--analog-max {}", config.glove.analog_max),
                detail: "the server takes raw values of 0 to 4095: give 1023 (AVR) or 4095 (ESP32)"
                    .into(),
            });
        }
        // The outputs first, so that a bad address fails before the glove is touched.
        let osc = match &config.osc {
            Some(o) => {
                let osc = OscOut::open(o, config.hand, start)?;
                report.emit(Event::OscTarget { addr: osc.target() });
                Some(osc)
            }
            None => None,
        };
        let slot = Arc::new(FfbSlot::default());
        let ffb = match config.ffb {
            Some(addr) => {
                let f = FfbIn::bind(addr, slot.clone()).await?;
                let addr = f.socket.local_addr().map_err(|e| BridgeError::Output {
                    what: format!("--ffb {addr}"),
                    detail: e.to_string(),
                })?;
                report.emit(Event::FfbListening { addr });
                Some(f)
            }
            None => None,
        };
        let http = config
            .server
            .http_client()
            .timeout(REQUEST_TIMEOUT)
            .build()
            .map_err(|e| ClientError::Other(format!("cannot make an HTTP client: {e}")))?;
        let port = serial::open_port(&config.port)?;
        report.emit(Event::PortOpened {
            path: config.port.path.display().to_string(),
        });
        let (tx, rx) = mpsc::channel(FRAME_QUEUE);
        let link = SerialLink::start(config.port.clone(), config.glove, port, tx, slot);
        let counters = link.counters.clone();
        let enter = config.attended.then(stdin_lines);
        let hand = config.hand.name();
        Ok(Bridge {
            start,
            server: config.server,
            http,
            user: config.user,
            mode: config.mode,
            analog_max: config.glove.analog_max,
            glove: config.glove,
            state_file: config.state_file,
            recalibrate: config.recalibrate,
            pose: config.pose,
            enroll: config.enroll,
            enrollment: config.enrollment,
            attended: config.attended,
            stream: StreamSettings {
                estimator: config.estimator,
                hand,
                joints: config.joints,
            },
            report,
            rx,
            link: Some(link),
            counters,
            ffb,
            enter,
            watch: RecalibrationWatch::new(&config.glove),
            osc,
            json: config.json.map(JsonOut::new),
            stopped: false,
            calibration: None,
            bad_lines_seen: 0,
            unknown_lines: 0,
            over_max_lines: 0,
            dropped_said: 0,
            ffb_refused_seen: 0,
            refused: 0,
            streamed: 0,
            answered: 0,
            not_streamed: 0,
            sessions: 0,
            interruptions: Vec::new(),
            recalibration_notices: 0,
            splay_sent: false,
        })
    }

    async fn run(&mut self, shutdown: &mut Shutdown<'_>) -> Result<(), BridgeError> {
        let Some(calibration) = self.calibration(shutdown).await? else {
            return Ok(());
        };
        self.calibration = Some(calibration.clone());
        self.stream(&calibration, shutdown).await
    }

    /// Stops the reader and sums up; the run's error, if any, wins.
    fn finish(mut self, result: Result<(), BridgeError>) -> Result<Summary, BridgeError> {
        if let Some(link) = self.link.take() {
            link.stop();
        }
        let c = &self.counters;
        let get = SerialCounters::get;
        let osc = self.osc.as_ref();
        let summary = Summary {
            calibration: self.calibration.clone(),
            lines: get(&c.lines),
            frames: get(&c.frames),
            bad_lines: get(&c.bad_lines),
            unknown_keys: get(&c.unknown_keys),
            over_max: get(&c.over_max),
            dropped: get(&c.dropped),
            answers: get(&c.answers),
            answers_failed: get(&c.answers_failed),
            ffb_answers: get(&c.ffb_answers),
            port_losses: get(&c.losses),
            port_reopens: get(&c.reopens),
            streamed: self.streamed,
            answered: self.answered,
            refused: self.refused,
            not_streamed: self.not_streamed,
            sessions: self.sessions,
            reconnects: reconnect::Summary::of(&self.interruptions),
            interruptions: std::mem::take(&mut self.interruptions),
            osc_poses: osc.map_or(0, |o| o.poses_sent),
            osc_datagrams: osc.map_or(0, |o| o.datagrams_sent),
            osc_dropped: osc.map_or(0, |o| o.datagrams_dropped),
            osc_skipped_by_rate: osc.map_or(0, |o| o.skipped_by_rate),
            json_lines: self.json.as_ref().map_or(0, |j| j.lines),
            ffb_received: self.ffb.as_ref().map_or(0, |f| f.received),
            ffb_refused: self.ffb.as_ref().map_or(0, |f| f.refused),
            recalibration_notices: self.recalibration_notices,
            splay_sent: self.splay_sent,
        };
        // A bridge that stopped on a start-up error (a state file it cannot read, a
        // server that refused the calibration) has nothing to sum up.
        if result.is_ok() || summary.calibration.is_some() {
            self.report.say(&summary.describe());
        }
        result.map(|()| summary)
    }

    // ----- input from the glove, the force-feedback socket and the terminal -----

    /// The next frame, Enter or stop; port troubles, bad lines and force-feedback
    /// datagrams are dealt with on the way. Cancel-safe: nothing is awaited after
    /// something is received.
    async fn next_input(&mut self, shutdown: &mut Shutdown<'_>) -> Result<Input, BridgeError> {
        loop {
            if self.stopped {
                return Ok(Input::Stop);
            }
            enum Got {
                Stop,
                Serial(Option<SerialEvent>),
                Ffb(std::io::Result<usize>),
                Enter(Option<()>),
            }
            let got = tokio::select! {
                biased;
                _ = shutdown.as_mut() => Got::Stop,
                e = self.rx.recv() => Got::Serial(e),
                r = recv_ffb(self.ffb.as_mut()) => Got::Ffb(r),
                l = recv_enter(self.enter.as_mut()) => Got::Enter(l),
            };
            match got {
                Got::Stop => {
                    self.stopped = true;
                    return Ok(Input::Stop);
                }
                Got::Serial(None) => return Err(BridgeError::ReaderGone),
                Got::Serial(Some(SerialEvent::Frame { frame, at })) => {
                    self.observe(&frame);
                    return Ok(Input::Frame(frame, at));
                }
                Got::Serial(Some(e)) => self.port_event(e),
                Got::Ffb(r) => self.ffb_datagram(r),
                Got::Enter(Some(())) => return Ok(Input::Enter),
                Got::Enter(None) => {
                    self.enter = None;
                    return Ok(Input::StdinClosed);
                }
            }
        }
    }

    fn port_event(&mut self, e: SerialEvent) {
        let event = match e {
            // Frames are taken by next_input before they come here.
            SerialEvent::Frame { .. } => return,
            SerialEvent::BadLine { error } => {
                self.bad_lines_seen += 1;
                if !worth_saying(self.bad_lines_seen) {
                    return;
                }
                Event::BadLine {
                    count: self.bad_lines_seen,
                    error,
                }
            }
            SerialEvent::Lost { error } => Event::PortLost { error },
            SerialEvent::Waiting { attempts, error } => Event::PortWaiting { attempts, error },
            SerialEvent::Reopened { attempts } => {
                // A glove that was unplugged has restarted its firmware's range.
                self.watch.restart();
                Event::PortReopened { attempts }
            }
        };
        self.report.emit(event);
    }

    fn ffb_datagram(&mut self, r: std::io::Result<usize>) {
        let Some(ffb) = self.ffb.as_mut() else { return };
        let event = match r {
            Ok(n) => match ffb.take(n) {
                Ok(values) => {
                    if !self.report.wants_frame_events() {
                        return;
                    }
                    Event::FfbReceived { values }
                }
                Err(error) => {
                    self.ffb_refused_seen += 1;
                    if !worth_saying(self.ffb_refused_seen) {
                        return;
                    }
                    Event::FfbRefused {
                        count: self.ffb_refused_seen,
                        error,
                    }
                }
            },
            // A UDP receive error (an ICMP error of an earlier send): nothing to do.
            Err(_) => return,
        };
        self.report.emit(event);
    }

    /// What every frame is checked for, whatever the bridge is doing with it.
    fn observe(&mut self, frame: &GloveFrame) {
        if frame.unknown_keys > 0 {
            self.unknown_lines += 1;
            if worth_saying(self.unknown_lines) {
                let total = SerialCounters::get(&self.counters.unknown_keys);
                self.report.emit(Event::UnknownKeys {
                    lines: self.unknown_lines,
                    total,
                });
            }
        }
        if frame.over_max | frame.below_zero != 0 {
            self.over_max_lines += 1;
            if worth_saying(self.over_max_lines) {
                let total = SerialCounters::get(&self.counters.over_max);
                self.report.emit(Event::OverMax {
                    lines: self.over_max_lines,
                    total,
                    analog_max: self.analog_max,
                });
            }
        }
        let dropped = SerialCounters::get(&self.counters.dropped);
        if dropped > self.dropped_said && worth_saying(dropped) {
            self.dropped_said = dropped;
            self.report.emit(Event::FellBehind { dropped });
        }
        if let Some(notice) = self.watch.observe_frame(frame) {
            self.recalibration_notices += 1;
            self.report.emit(Event::Recalibration {
                fingers: notice.fingers,
                message: notice.message,
            });
        }
    }

    /// Runs `fut` while frames keep being read (and dropped, counted as not streamed);
    /// `None` when the bridge is stopped meanwhile.
    async fn meanwhile<T>(
        &mut self,
        fut: impl Future<Output = T>,
        shutdown: &mut Shutdown<'_>,
    ) -> Result<Option<T>, BridgeError> {
        let mut fut = std::pin::pin!(fut);
        loop {
            let input = tokio::select! {
                v = &mut fut => return Ok(Some(v)),
                i = self.next_input(shutdown) => i?,
            };
            match input {
                Input::Stop => return Ok(None),
                Input::Frame(..) => self.not_streamed += 1,
                Input::Enter | Input::StdinClosed => {}
            }
        }
    }

    // ----- the calibration -----

    /// The calibration to stream to: the state file's, when it fits and the server
    /// still has it, else a new one from the guided poses. `None`: stopped meanwhile.
    async fn calibration(
        &mut self,
        shutdown: &mut Shutdown<'_>,
    ) -> Result<Option<String>, BridgeError> {
        let record = state_file::load(&self.state_file)?;
        let mut user = self.user.clone();
        let mut mode = self.mode.clone();
        if let Some(rec) = record {
            let wanted = state_file::Wanted {
                server: &self.server.http,
                user: self.user.as_deref(),
                mode: self.mode.as_ref(),
                analog_max: self.analog_max,
            };
            let reason = if self.recalibrate {
                Some("--recalibrate was given".to_string())
            } else if let Some(why) = rec.mismatch(&wanted) {
                Some(format!(
                    "the state file's calibration {} does not fit: {why}",
                    rec.calibration
                ))
            } else {
                let check = calibration_exists(
                    self.server.clone(),
                    self.http.clone(),
                    rec.calibration.clone(),
                );
                let Some(exists) = self.meanwhile(check, shutdown).await? else {
                    return Ok(None);
                };
                match exists? {
                    None => {
                        self.report.emit(Event::Reusing {
                            calibration: rec.calibration.clone(),
                            hand_size_cm: rec.hand_size_cm,
                        });
                        if self.enroll {
                            return self.enroll_in_place(rec, shutdown).await;
                        }
                        return Ok(Some(rec.calibration));
                    }
                    Some(why) => Some(format!(
                        "the state file's calibration {} is no longer on the server ({why})",
                        rec.calibration
                    )),
                }
            };
            if let Some(reason) = reason {
                self.report.emit(Event::Recalibrating { reason });
            }
            user = user.or(Some(rec.user));
            mode = mode.or(Some(rec.mode));
        } else {
            self.report.emit(Event::Recalibrating {
                reason: format!("no calibration kept yet ({})", self.state_file.display()),
            });
        }
        let Some(captured) = self.guided(shutdown).await? else {
            return Ok(None);
        };
        let user = user.unwrap_or_else(login_name);
        // --enroll on a new calibration: the trials go with it.
        let mode = if self.enroll {
            Some(CalibrationMode::Enrolled)
        } else {
            mode
        };
        let mut flow = None;
        if mode == Some(CalibrationMode::Enrolled) {
            let what = "reading the base persons' motions (GET /v1/base-persons)";
            let (server, http) = (self.server.clone(), self.http.clone());
            let read = async move { server.get_json(&http, "/v1/base-persons", what).await };
            let Some(bases) = self.meanwhile(read, shutdown).await? else {
                return Ok(None);
            };
            let motions = enroll::common_motions(&bases?);
            if motions.is_empty() {
                return Err(BridgeError::NoMotions {
                    what: "the server's base persons have no motion in common".into(),
                });
            }
            flow = Some(EnrollFlow::new(&motions, self.enrollment, self.attended));
        }
        let created = loop {
            let trials = match flow.as_mut() {
                Some(flow) => {
                    if self.record_trials(flow, shutdown).await?.is_none() {
                        return Ok(None);
                    }
                    Some(flow.trials().to_vec())
                }
                None => None,
            };
            let body = captured.body(&user, mode.as_ref(), trials.as_deref());
            let (server, http) = (self.server.clone(), self.http.clone());
            let create = async move { server.create_calibration(&http, &body).await };
            let Some(created) = self.meanwhile(create, shutdown).await? else {
                return Ok(None);
            };
            match created {
                Ok(c) => break c,
                Err(e) => self.refused_trial(e, flow.as_mut())?,
            }
        };
        // The mode the server made it in: its default when none was asked for.
        let mode = created
            .mode
            .clone()
            .or(mode)
            .unwrap_or(CalibrationMode::Blend);
        let record = StateRecord {
            version: state_file::VERSION,
            server: self.server.http.clone(),
            calibration: created.id.clone(),
            user,
            mode,
            analog_max: self.analog_max,
            hand_size_cm: created.hand_size_cm,
            created_unix_ms: reconnect::unix_ms(),
        };
        state_file::save(&self.state_file, &record)?;
        self.report.emit(Event::Calibrated {
            calibration: created.id.clone(),
            hand_size_cm: created.hand_size_cm,
            state_file: self.state_file.display().to_string(),
        });
        Ok(Some(created.id))
    }

    /// `--enroll` on the state file's calibration: its motions recorded and added to it
    /// in place (`POST /v1/calibrations/{id}/enrollment`); the record's mode is
    /// `enrolled` after, as the server's is. `None`: stopped meanwhile.
    async fn enroll_in_place(
        &mut self,
        mut rec: StateRecord,
        shutdown: &mut Shutdown<'_>,
    ) -> Result<Option<String>, BridgeError> {
        let id = rec.calibration.clone();
        let what = format!("reading calibration {id} (GET /v1/calibrations/{id})");
        let (server, http, path) = (
            self.server.clone(),
            self.http.clone(),
            format!("/v1/calibrations/{id}"),
        );
        let read = async move { server.get_json(&http, &path, &what).await };
        let Some(cal) = self.meanwhile(read, shutdown).await? else {
            return Ok(None);
        };
        let motions = enroll::calibration_motions(&cal?);
        if motions.is_empty() {
            return Err(BridgeError::NoMotions {
                what: format!("calibration {id}'s model has no motions"),
            });
        }
        let mut flow = EnrollFlow::new(&motions, self.enrollment, self.attended);
        loop {
            if self.record_trials(&mut flow, shutdown).await?.is_none() {
                return Ok(None);
            }
            let body = enroll::enrollment_body(flow.trials());
            let (server, http, cal) = (self.server.clone(), self.http.clone(), id.clone());
            let send = async move { server.enroll_calibration(&http, &cal, &body).await };
            let Some(sent) = self.meanwhile(send, shutdown).await? else {
                return Ok(None);
            };
            match sent {
                Ok(_) => break,
                Err(e) => self.refused_trial(e, Some(&mut flow))?,
            }
        }
        rec.mode = CalibrationMode::Enrolled;
        state_file::save(&self.state_file, &rec)?;
        self.report.emit(Event::Enrolled {
            calibration: id.clone(),
            trials: flow.trials().len(),
        });
        Ok(Some(id))
    }

    /// A request with trials failed: a 422 naming a trial is redone when a person is
    /// there (the trial dropped, its motion recorded again before the request is sent
    /// again); anything else is the error it is.
    fn refused_trial(
        &mut self,
        e: ClientError,
        flow: Option<&mut EnrollFlow>,
    ) -> Result<(), BridgeError> {
        let (
            ClientError::Status {
                status: 422,
                problem,
                ..
            },
            Some(flow),
        ) = (&e, flow)
        else {
            return Err(e.into());
        };
        let Some(k) = enroll::refused_trial(problem) else {
            return Err(e.into());
        };
        if !self.attended {
            return Err(BridgeError::EnrollmentRefused {
                detail: problem.clone(),
            });
        }
        let Some(motion) = flow.redo(k) else {
            return Err(e.into());
        };
        self.report.emit(Event::MotionRetry {
            retry: TrialRetry::Refused {
                motion,
                detail: problem.clone(),
            },
            attended: true,
        });
        Ok(())
    }

    /// Records the flow's motions still to come; `None`: stopped meanwhile.
    async fn record_trials(
        &mut self,
        flow: &mut EnrollFlow,
        shutdown: &mut Shutdown<'_>,
    ) -> Result<Option<()>, BridgeError> {
        let Some(first) = flow.motion().map(str::to_string) else {
            return Ok(Some(()));
        };
        if flow.trials().is_empty() {
            self.report.emit(Event::EnrollmentStarted {
                motions: flow.pending(),
                attended: self.attended,
                frames: flow.settings().frames,
            });
        }
        self.motion_started(first);
        loop {
            let step = match self.next_input(shutdown).await? {
                Input::Stop => return Ok(None),
                Input::Enter => match flow.enter() {
                    Some(step) => step,
                    None => continue,
                },
                Input::StdinClosed => {
                    if self.attended {
                        self.attended = false;
                        flow.unattend();
                        self.report.say(&format!(
                            "standard input closed: each motion is recorded for {} frames",
                            flow.settings().frames
                        ));
                    }
                    continue;
                }
                Input::Frame(frame, _) => {
                    self.not_streamed += 1;
                    flow.push(frame.curls)
                }
            };
            match step {
                EnrollStep::Waiting { .. } | EnrollStep::Recording { .. } => {}
                EnrollStep::Retry(retry) => self.report.emit(Event::MotionRetry {
                    retry,
                    attended: flow.waiting(),
                }),
                EnrollStep::Recorded { motion, frames } => {
                    self.report.emit(Event::MotionRecorded { motion, frames });
                    match flow.motion() {
                        Some(next) => self.motion_started(next.to_string()),
                        None => return Ok(Some(())),
                    }
                }
            }
        }
    }

    fn motion_started(&mut self, motion: String) {
        self.report.emit(Event::MotionStarted {
            motion,
            attended: self.attended,
        });
    }

    /// The guided poses; `None`: stopped meanwhile.
    async fn guided(
        &mut self,
        shutdown: &mut Shutdown<'_>,
    ) -> Result<Option<Captured>, BridgeError> {
        let mut flow = PoseFlow::new(self.pose, self.attended);
        let attended = self.attended;
        self.report.emit(Event::CalibrationStarted {
            attended,
            frames: flow.settings().frames,
        });
        self.pose_started(Pose::Open, &flow);
        loop {
            let (frame, _) = match self.next_input(shutdown).await? {
                Input::Stop => return Ok(None),
                Input::Enter => {
                    if flow.waiting() {
                        flow.arm();
                    }
                    continue;
                }
                Input::StdinClosed => {
                    if self.attended {
                        self.attended = false;
                        flow.unattend();
                        self.report.say(
                            "standard input closed: each pose is taken as soon as it is held still",
                        );
                    }
                    continue;
                }
                Input::Frame(f, at) => (f, at),
            };
            self.not_streamed += 1;
            match flow.push(frame.curls) {
                Step::Collecting { still, .. } => self.report.held(still),
                Step::Waiting { .. } => {}
                Step::Retry(retry) => self.report.emit(Event::PoseRetry {
                    retry,
                    attended: flow.waiting(),
                }),
                Step::Taken { pose, mean } => {
                    self.report.emit(Event::PoseTaken { pose, mean });
                    match flow.pose() {
                        Some(next) => self.pose_started(next, &flow),
                        None => return Ok(flow.captured()),
                    }
                }
            }
        }
    }

    fn pose_started(&mut self, pose: Pose, flow: &PoseFlow) {
        self.report.emit(Event::PoseStarted {
            pose,
            attended: self.attended,
        });
        self.report.bar_length(flow.settings().frames);
    }

    // ----- streaming -----

    /// Streams until stopped; reopens the session whenever it drops.
    async fn stream(
        &mut self,
        calibration: &str,
        shutdown: &mut Shutdown<'_>,
    ) -> Result<(), BridgeError> {
        let (server, cal) = (self.server.clone(), calibration.to_string());
        let connect = async move { server.connect(&cal).await };
        let Some(first) = self.meanwhile(connect, shutdown).await? else {
            return Ok(());
        };
        let mut session = match first {
            Ok(ws) => self.start_session(ws).await,
            Err(e) if reconnect::worth_retrying(&e) => {
                Err(format!("the first session failed: {e}"))
            }
            Err(e) => return Err(gone_or(e, calibration)),
        };
        let mut answers = AnswerClock {
            waiting: None,
            last: Instant::now(),
        };
        loop {
            // Stream on the session until it drops (or never opened): why, and the
            // first frame it left unanswered.
            let (cause, first) = match session {
                Ok(mut s) => match self.on_session(&mut s, &mut answers, shutdown).await? {
                    Some(cause) => (cause, s.first_in_flight()),
                    None => {
                        let _ = tokio::time::timeout(
                            Duration::from_secs(2),
                            futures_util::SinkExt::close(&mut s.ws),
                        )
                        .await;
                        return Ok(());
                    }
                },
                Err(cause) => (cause, None),
            };
            // The frames in flight are lost; the next session goes on from the next.
            let mut event = Interruption::new(
                self.sessions.saturating_sub(1),
                cause,
                tokio::time::Instant::from_std(self.start),
                first.unwrap_or(self.streamed),
                self.streamed,
            );
            self.report.emit(Event::ServerLost {
                description: format!(
                    "no session with the server ({}): {} frames lost in flight; reconnecting",
                    event.cause, event.lost_in_flight
                ),
            });
            let dropped_at = Instant::now();
            let Some(ws) = self.reopen(calibration, &mut event, shutdown).await? else {
                self.interruptions.push(event);
                return Ok(());
            };
            event.reopen_ms = Some(dropped_at.elapsed().as_secs_f64() * 1000.0);
            answers.waiting = Some((self.interruptions.len(), answers.last));
            self.interruptions.push(event);
            session = self.start_session(ws).await;
        }
    }

    /// Streams on one session: `Some(why)` when it drops, `None` when the bridge stops.
    async fn on_session(
        &mut self,
        s: &mut Session,
        answers: &mut AnswerClock,
        shutdown: &mut Shutdown<'_>,
    ) -> Result<Option<String>, BridgeError> {
        loop {
            enum Got {
                Input(Input),
                Ws(Option<Result<Message, tokio_tungstenite::tungstenite::Error>>),
            }
            let got = tokio::select! {
                i = self.next_input(shutdown) => Got::Input(i?),
                m = s.ws.next() => Got::Ws(m),
            };
            let cause = match got {
                Got::Input(Input::Stop) => return Ok(None),
                Got::Input(Input::Enter | Input::StdinClosed) => continue,
                Got::Input(Input::Frame(frame, at)) => {
                    // The parser clamped the values into 0..=analog_max (and counted
                    // those it did).
                    let splay = frame
                        .splay
                        .map(|s| s.map(|v| crate::glove::splay_degrees(v, &self.glove)));
                    let seq = self.streamed;
                    let t_ms = (at - self.start).as_secs_f64() * 1000.0;
                    self.splay_sent |= splay.is_some() && s.takes_splay();
                    self.streamed += 1;
                    match s
                        .send_frame(seq, &frame.curls, splay.as_ref(), at, t_ms)
                        .await
                    {
                        Err(cause) => cause,
                        Ok(()) => {
                            if self.report.wants_frame_events() {
                                self.report.emit(Event::Sent { seq });
                            }
                            continue;
                        }
                    }
                }
                Got::Ws(Some(Ok(Message::Text(t)))) => {
                    let known = s.contract().is_some();
                    let answered = s.answer(t.as_str()).await?;
                    if !known && let Some(contract) = s.contract() {
                        self.report.emit(Event::Streaming {
                            session: self.sessions - 1,
                            contract,
                        });
                    }
                    if let Answered::Angles { .. } | Answered::Refused { .. } = answered {
                        answers.answered(&mut self.interruptions);
                    }
                    self.answered_frame(answered, t.as_str())?;
                    continue;
                }
                Got::Ws(Some(Ok(Message::Close(Some(f))))) => format!(
                    "the server closed the stream: {} {}",
                    u16::from(f.code),
                    f.reason
                ),
                Got::Ws(Some(Ok(Message::Close(None)))) => {
                    "the server closed the stream without a code".into()
                }
                // Pings are answered by the WebSocket library; nothing else comes.
                Got::Ws(Some(Ok(_))) => continue,
                Got::Ws(Some(Err(e))) => format!("read failed: {e}"),
                Got::Ws(None) => "the server ended the stream".into(),
            };
            return Ok(Some(cause));
        }
    }

    async fn start_session(&mut self, ws: crate::client::ClientStream) -> Result<Session, String> {
        self.sessions += 1;
        Session::start(ws, self.stream.clone()).await
    }

    /// Opens a new session, trying until it opens, the bridge stops (`None`) or the
    /// server answers what will not change (the calibration was deleted).
    async fn reopen(
        &mut self,
        calibration: &str,
        event: &mut Interruption,
        shutdown: &mut Shutdown<'_>,
    ) -> Result<Option<crate::client::ClientStream>, BridgeError> {
        let since = Instant::now();
        let not_streamed_before = self.not_streamed;
        loop {
            let (server, cal) = (self.server.clone(), calibration.to_string());
            let round = async move {
                reconnect::reopen(&server, &cal, tokio::time::Instant::now() + RECONNECT_ROUND)
                    .await
            };
            let r = self.meanwhile(round, shutdown).await?;
            event.not_sent = self.not_streamed - not_streamed_before;
            match r {
                None => {
                    event.failed = Some("the bridge was stopped".into());
                    return Ok(None);
                }
                Some(Ok((ws, attempts))) => {
                    event.attempts += attempts;
                    return Ok(Some(ws));
                }
                Some(Err(e)) if matches!(e, ClientError::Other(_)) => {
                    // A round ran out: say so and go on trying.
                    self.report.emit(Event::ServerWaiting {
                        seconds: since.elapsed().as_secs_f64(),
                        error: e.to_string(),
                    });
                }
                Some(Err(e)) => {
                    event.failed = Some(e.to_string());
                    return Err(gone_or(e, calibration));
                }
            }
        }
    }

    /// Passes one answer on to the outputs.
    fn answered_frame(&mut self, answered: Answered, text: &str) -> Result<(), BridgeError> {
        match answered {
            Answered::Config => Ok(()),
            Answered::Refused { seq, detail } => {
                self.refused += 1;
                if worth_saying(self.refused) {
                    self.report.emit(Event::Refused {
                        count: self.refused,
                        seq,
                        detail,
                    });
                }
                Ok(())
            }
            Answered::Angles { seq, angles, .. } => {
                self.answered += 1;
                let now = Instant::now();
                let chatty = self.report.wants_frame_events();
                if let Some(osc) = self.osc.as_mut() {
                    let angles = JointAngles::from_fn(|f, j| angles[f][j]);
                    match osc.send(&angles, now) {
                        Ok(Some(datagrams)) if chatty => {
                            self.report.emit(Event::OscSent { seq, datagrams })
                        }
                        Ok(_) => {}
                        Err(detail) => {
                            return Err(BridgeError::Output {
                                what: "--osc".into(),
                                detail,
                            });
                        }
                    }
                }
                if let Some(json) = self.json.as_mut() {
                    json.answer(text).map_err(|e| BridgeError::Output {
                        what: "--json".into(),
                        detail: format!("cannot write to standard output: {e}"),
                    })?;
                }
                if chatty {
                    self.report.emit(Event::Answered { seq });
                }
                Ok(())
            }
        }
    }
}

/// When the answers stopped and came back, for the drops' gaps.
struct AnswerClock {
    /// The drop whose new session has not answered yet, and the last answer before it.
    waiting: Option<(usize, Instant)>,
    last: Instant,
}

impl AnswerClock {
    /// An answer came now: the drop waited on (if any) has its gap.
    fn answered(&mut self, interruptions: &mut [Interruption]) {
        let now = Instant::now();
        if let Some((i, before)) = self.waiting.take() {
            interruptions[i].gap_ms = Some((now - before).as_secs_f64() * 1000.0);
        }
        self.last = now;
    }
}

/// A refusal of the stream as an error: a calibration the server no longer has is
/// named so, with what to do.
fn gone_or(e: ClientError, calibration: &str) -> BridgeError {
    match e {
        ClientError::Refused {
            status: 404,
            problem,
            ..
        } => BridgeError::CalibrationGone {
            id: calibration.to_string(),
            detail: problem,
        },
        e => BridgeError::Client(e),
    }
}

/// `GET /v1/calibrations/{id}`: `None` when the server has it, else why not (404's
/// problem); other answers are errors.
async fn calibration_exists(
    server: Endpoint,
    http: reqwest::Client,
    id: String,
) -> Result<Option<String>, BridgeError> {
    let what = format!("checking calibration {id} (GET /v1/calibrations/{id})");
    let mut req = http.get(format!("{}/v1/calibrations/{id}", server.http));
    if let Some(t) = &server.token {
        req = req.bearer_auth(t);
    }
    let resp = req.send().await.map_err(|source| ClientError::Http {
        what: what.clone(),
        source,
    })?;
    let status = resp.status().as_u16();
    let body = resp.bytes().await.unwrap_or_default();
    match status {
        200 => Ok(None),
        404 => Ok(Some(crate::client::problem_text(status, &body))),
        _ => Err(ClientError::Status {
            what,
            status,
            problem: crate::client::problem_text(status, &body),
        }
        .into()),
    }
}

/// The login name, for a calibration made without `--user`.
fn login_name() -> String {
    ["USER", "LOGNAME"]
        .iter()
        .filter_map(|k| std::env::var(k).ok())
        .map(|n| n.trim().to_string())
        .find(|n| !n.is_empty())
        .unwrap_or_else(|| "glove".into())
}

/// Lines typed on standard input (Enter presses), read by a thread of their own.
fn stdin_lines() -> mpsc::UnboundedReceiver<()> {
    let (tx, rx) = mpsc::unbounded_channel();
    std::thread::Builder::new()
        .name("bridge-stdin".into())
        .spawn(move || {
            let mut line = String::new();
            while std::io::stdin().read_line(&mut line).is_ok_and(|n| n > 0) {
                line.clear();
                if tx.send(()).is_err() {
                    return;
                }
            }
        })
        .expect("spawn the standard input reader");
    rx
}

async fn recv_ffb(ffb: Option<&mut FfbIn>) -> std::io::Result<usize> {
    match ffb {
        Some(f) => f.socket.recv(&mut f.buf).await,
        None => std::future::pending().await,
    }
}

async fn recv_enter(enter: Option<&mut mpsc::UnboundedReceiver<()>>) -> Option<()> {
    match enter {
        Some(rx) => rx.recv().await,
        None => std::future::pending().await,
    }
}
