//! `handfit replay`: streams a recording (JSON, as posted to `/v1/base-persons`, or CSV
//! with one frame of 5 numbers per line) to a calibration and prints every answer as a
//! JSON line; with `--simulate`, makes a simulated user, calibrates it on the server from
//! its fist, streams its motions and reports the joint-angle error against the truth.
//! `--rate` paces the frames as a glove would; without it they go as fast as the window
//! allows, but never faster than a server with the default `--ws-max-frame-rate`
//! takes (1000 per second: past it the server closes the stream with 4029, and a
//! window of answers alone does not keep under it against a fast server and a long
//! recording). `--reconnect` replaces a session that
//! drops and goes on from the next frame, reporting the frames lost in flight and how
//! long the answers stopped ([`crate::client::reconnect`]).
use super::CliError;
use crate::client::reconnect::{self, Interruption, Summary};
use crate::client::{self, ClientStream, Endpoint};
use crate::estimation::{EstimatorKind, JointAngles, Recording, Sensors};
use crate::sim::{BOTTLE, CANDIDATE_2, SimPerson};
use crate::ws::protocol::{self, ServerFrame};
use futures_util::{SinkExt, StreamExt};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;
use tokio::time::{Instant, MissedTickBehavior};
use tokio_tungstenite::tungstenite::Message;

#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The server, `ws://HOST:PORT` or `http://HOST:PORT` (`wss://` or `https://` for
    /// one with TLS).
    #[arg(long, default_value = "ws://127.0.0.1:8080")]
    pub url: String,
    /// The calibration to stream to (not with `--simulate`, which makes its own).
    #[arg(long, required_unless_present = "simulate")]
    pub calibration: Option<String>,
    /// A recording: `.json` (`{"name", "hand_size_cm", "fist", "motions"}`) or CSV,
    /// one frame of 5 sensor values per line.
    #[arg(required_unless_present = "simulate", conflicts_with = "simulate")]
    pub file: Option<PathBuf>,
    /// Make a simulated user instead, calibrate it from its fist and stream its motions.
    #[arg(long, conflicts_with = "calibration")]
    pub simulate: bool,
    /// Hand size of the simulated user, cm.
    #[arg(long, default_value_t = 19.0)]
    pub hand_size: f64,
    /// Seed of the simulated user.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Trials per motion of the simulated user.
    #[arg(long, default_value_t = 3)]
    pub trials: usize,
    /// With `--simulate`: how the simulated user is calibrated.
    #[arg(long, value_enum, default_value_t, requires = "simulate")]
    pub mode: client::SimulatedMode,
    /// `likelihood`, `euclidean`, `correlation` or `adaptive` (an adaptive
    /// calibration's); by default the calibration's own.
    #[arg(long, value_parser = parse_estimator)]
    pub estimator: Option<EstimatorKind>,
    /// Frames in flight before waiting for answers.
    #[arg(long, default_value_t = 32)]
    pub window: usize,
    /// Frames per second, as a glove sends them; by default as fast as the window
    /// allows, up to the server's default frame rate (1000 per second: a server with
    /// a lower `--ws-max-frame-rate` needs `--rate` below it).
    #[arg(long, value_parser = parse_rate)]
    pub rate: Option<f64>,
    /// When the session drops, open a new one on the same calibration and go on from
    /// the next frame not sent; the frames in flight at the drop are reported as lost.
    #[arg(long)]
    pub reconnect: bool,
    /// With `--reconnect`: give up when no new session opens within this many seconds.
    #[arg(long, default_value_t = 30.0, value_parser = parse_rate)]
    pub reconnect_timeout: f64,
    /// Print only the summary, not every answer.
    #[arg(long)]
    pub quiet: bool,
    /// A client token (needed when the server sets HANDFIT_CLIENT_TOKENS).
    #[arg(long, env = "HANDFIT_CLIENT_TOKEN")]
    pub token: Option<String>,
    /// For an https:// or wss:// server: a PEM file of CA certificates (or the
    /// server's self-signed certificate) to trust besides the built-in Mozilla roots.
    #[arg(long, env = "HANDFIT_CA_FILE", value_name = "FILE")]
    pub ca_file: Option<PathBuf>,
    /// With `--simulate`: keep the calibration made for the simulated user; by default
    /// it is deleted at the end.
    #[arg(long)]
    pub keep_calibration: bool,
}

/// A positive, finite number.
fn parse_rate(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v.is_finite() => Ok(v),
        _ => Err(format!("{s:?} is not a positive number")),
    }
}

/// An estimator a streaming tool can ask for by name (`replay`, `bridge`): every one but
/// `object_shape`, which needs the grasped object's size.
pub(crate) fn parse_estimator(s: &str) -> Result<EstimatorKind, String> {
    serde_json::from_value(serde_json::Value::String(s.to_string()))
        .ok()
        .filter(|k| *k != EstimatorKind::ObjectShape)
        .ok_or_else(|| {
            format!(
                "unknown estimator {s:?}: likelihood, euclidean, correlation or adaptive \
                 (object_shape needs the object's size, which a streaming tool does not send)"
            )
        })
}

/// One group of frames streamed together, with the angles they should give if known.
struct Segment {
    name: String,
    frames: Vec<Sensors>,
    truth: Option<Vec<JointAngles>>,
}

pub async fn run(args: ReplayArgs) -> Result<(), CliError> {
    let endpoint =
        Endpoint::parse(&args.url, args.token.clone())?.with_ca_file(args.ca_file.as_deref())?;
    if args.simulate {
        let (calibration, segments) = simulated(&endpoint, &args).await?;
        let result = replay(&endpoint, &calibration, &segments, &args).await;
        if !args.keep_calibration {
            let http = endpoint
                .http_client()
                .timeout(Duration::from_secs(30))
                .build()?;
            match endpoint.delete_calibration(&http, &calibration).await {
                Ok(()) => {
                    eprintln!("deleted calibration {calibration} (--keep-calibration keeps it)")
                }
                // The replay's own error (a server that stopped, say) is the one to
                // show; that the clean-up failed too is a consequence.
                Err(e) if result.is_err() => eprintln!("{e}"),
                Err(e) => return Err(e.into()),
            }
        }
        result
    } else {
        let file = args.file.as_deref().expect("clap requires FILE");
        let cal = args
            .calibration
            .clone()
            .expect("clap requires --calibration");
        replay(&endpoint, &cal, &read_file(file)?, &args).await
    }
}

/// Streams `segments` to `calibration` and prints the answers and the errors.
async fn replay(
    endpoint: &Endpoint,
    calibration: &str,
    segments: &[Segment],
    args: &ReplayArgs,
) -> Result<(), CliError> {
    // Every frame in order, its seq its index; which segment and frame each one is.
    let frames: Vec<Sensors> = segments
        .iter()
        .flat_map(|s| s.frames.iter().copied())
        .collect();
    let owner: Vec<(usize, usize)> = segments
        .iter()
        .enumerate()
        .flat_map(|(si, s)| (0..s.frames.len()).map(move |fi| (si, fi)))
        .collect();
    let total = frames.len();
    let bar = indicatif::ProgressBar::new(total as u64).with_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames {msg}")
            .expect("valid template"),
    );
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    // Per segment: the sum of absolute errors and how many angles it covers.
    let mut errors = vec![(0.0, 0usize); segments.len()];
    let mut answered = 0usize;
    let mut refused = 0usize;
    let mut run = Run::default();
    let streamed = stream(
        endpoint,
        calibration,
        &frames,
        args,
        &bar,
        &mut run,
        |seq, a| {
            let (si, fi) = owner[seq as usize];
            let seg = &segments[si];
            bar.set_message(seg.name.clone());
            answered += 1;
            if !args.quiet {
                writeln!(
                    out,
                    "{}",
                    serde_json::to_string(&answer_json(&seg.name, a))?
                )?;
            }
            match (&a.angles, &seg.truth) {
                (Some(angles), Some(truth)) => {
                    let t = &truth[fi];
                    for (f, row) in angles.iter().enumerate() {
                        for (j, v) in row.iter().enumerate() {
                            errors[si].0 += (v - t[(f, j)]).abs();
                            errors[si].1 += 1;
                        }
                    }
                }
                (None, _) => refused += 1,
                _ => {}
            }
            Ok(())
        },
    )
    .await;
    out.flush()?;
    bar.finish_and_clear();
    // A stream refused at the start (no such calibration, a bad token) sent nothing:
    // the error says what the server said, and there is nothing to sum up.
    if !run.opened {
        return streamed;
    }
    let lost: u64 = run.interruptions.iter().map(|i| i.lost_in_flight).sum();
    eprintln!(
        "{} frames streamed to calibration {calibration}: {answered} answered, \
         {refused} refused, {lost} lost in flight",
        run.sent
    );
    if run.sent < total as u64 {
        eprintln!(
            "{} of {total} frames were not sent",
            total as u64 - run.sent
        );
    }
    for i in &run.interruptions {
        eprintln!("{}", i.describe());
    }
    if args.reconnect {
        eprintln!("{}", Summary::of(&run.interruptions).describe());
    }
    streamed?;
    if errors.iter().any(|e| e.1 > 0) {
        eprintln!("mean absolute joint-angle error (degrees):");
        for (seg, (sum, n)) in segments.iter().zip(&errors) {
            if *n > 0 {
                eprintln!(
                    "  {:<24} {:6.2}  ({} frames)",
                    seg.name,
                    sum / *n as f64,
                    n / 15
                );
            }
        }
        let (sum, n) = errors.iter().fold((0.0, 0), |(s, n), e| (s + e.0, n + e.1));
        eprintln!("  {:<24} {:6.2}", "all", sum / n as f64);
    }
    if refused > 0 {
        return Err(format!("{refused} frames were refused by the server").into());
    }
    Ok(())
}

fn answer_json<'a>(segment: &'a str, a: &'a ServerFrame) -> AnswerOut<'a> {
    AnswerOut { segment, a }
}

#[derive(serde::Serialize)]
struct AnswerOut<'a> {
    segment: &'a str,
    #[serde(flatten)]
    a: &'a ServerFrame,
}

/// Opens a session and, when one is asked for, sets its estimator.
async fn open(
    endpoint: &Endpoint,
    calibration: &str,
    estimator: Option<EstimatorKind>,
) -> Result<ClientStream, CliError> {
    let mut ws = endpoint.connect(calibration).await?;
    if let Some(e) = estimator {
        configure(&mut ws, e).await?;
    }
    Ok(ws)
}

/// Sends a config message and waits for its acknowledgement.
async fn configure(ws: &mut ClientStream, e: EstimatorKind) -> Result<(), CliError> {
    let msg = serde_json::json!({"type": "config", "estimator": e});
    ws.send(Message::text(msg.to_string())).await?;
    let a = next_answer(ws).await?;
    match a.kind.as_deref() {
        Some("config") => Ok(()),
        _ => Err(format!("the server did not accept the estimator: {a:?}").into()),
    }
}

/// How long an answer may take before the session is taken as lost.
const ANSWER_TIMEOUT: Duration = Duration::from_secs(30);

async fn next_answer(ws: &mut ClientStream) -> Result<ServerFrame, CliError> {
    loop {
        match tokio::time::timeout(ANSWER_TIMEOUT, ws.next()).await {
            Err(_) => return Err("no answer from the server for 30 s".into()),
            Ok(None) => return Err("the server ended the stream".into()),
            Ok(Some(Err(e))) => return Err(e.into()),
            Ok(Some(Ok(Message::Text(t)))) => return Ok(serde_json::from_str(t.as_str())?),
            Ok(Some(Ok(Message::Close(f)))) => {
                return Err(format!("the server closed the stream: {f:?}").into());
            }
            Ok(Some(Ok(_))) => {}
        }
    }
}

/// What a stream did, for the summary, also when it failed part-way.
#[derive(Debug, Default)]
struct Run {
    /// Whether the first session opened (it is refused before any frame otherwise).
    opened: bool,
    /// Frames sent, over all sessions: seq `0..sent`.
    sent: u64,
    /// Every drop of a session, and what followed it.
    interruptions: Vec<Interruption>,
}

/// Streams `frames` (seq = index) with at most `--window` unanswered, at `--rate` when
/// given; answers come back in order and go to `on_answer`. With `--reconnect`, a
/// session that drops is replaced and the frames go on from the next one not sent.
/// Each drop is added to `run`, with or without `--reconnect`, so that the frames it
/// left unanswered are counted.
async fn stream(
    endpoint: &Endpoint,
    calibration: &str,
    frames: &[Sensors],
    args: &ReplayArgs,
    bar: &indicatif::ProgressBar,
    run: &mut Run,
    mut on_answer: impl FnMut(u64, &ServerFrame) -> Result<(), CliError>,
) -> Result<(), CliError> {
    let start = Instant::now();
    let mut ws = open(endpoint, calibration, args.estimator).await?;
    run.opened = true;
    let n = frames.len() as u64;
    let window = args.window.max(1) as u64;
    // A frame is sent on a tick, never ahead of one: by any time the frames sent are at
    // most one more than the ticks elapsed, which a server's limit at this rate (with
    // any burst, its allowance full when the stream opens) always takes.
    let mut pace = {
        let rate = args
            .rate
            .unwrap_or(crate::config::defaults::WS_MAX_FRAME_RATE);
        let mut p = tokio::time::interval(Duration::from_secs_f64(1.0 / rate));
        p.set_missed_tick_behavior(MissedTickBehavior::Burst);
        p
    };
    // Frames `expected..next` are in flight on this session.
    let (mut next, mut expected) = (0u64, 0u64);
    let mut last_answer = Instant::now();
    // The drop whose new session has not answered yet, and the last answer before it.
    let mut waiting: Option<(usize, Instant)> = None;
    let mut buf = Vec::new();
    while expected < n {
        let can_send = next < n && next - expected < window;
        // The next frame as a message; counted as sent from here on.
        let mut take = |next: &mut u64| {
            protocol::write_client_frame(&mut buf, *next, &frames[*next as usize], None, None);
            *next += 1;
            run.sent = *next;
            Message::text(String::from_utf8(buf.clone()).expect("serde_json writes UTF-8"))
        };
        let dropped: Option<String> = tokio::select! {
            _ = pace.tick(), if can_send => {
                let m = take(&mut next);
                ws.send(m).await.err().map(|e| format!("send failed: {e}"))
            }
            m = ws.next() => match m {
                Some(Ok(Message::Text(t))) => {
                    let a: ServerFrame = serde_json::from_str(t.as_str())?;
                    if a.seq != Some(expected) {
                        return Err(format!("answer out of order: expected seq {expected}, got {a:?}").into());
                    }
                    let now = Instant::now();
                    if let Some((i, before)) = waiting.take() {
                        run.interruptions[i].gap_ms = Some((now - before).as_secs_f64() * 1000.0);
                    }
                    last_answer = now;
                    on_answer(expected, &a)?;
                    bar.inc(1);
                    expected += 1;
                    None
                }
                Some(Ok(Message::Close(f))) => Some(match f {
                    Some(f) => format!("the server closed the stream: {} {}", u16::from(f.code), f.reason),
                    None => "the server closed the stream without a code".into(),
                }),
                Some(Ok(_)) => None,
                Some(Err(e)) => Some(format!("read failed: {e}")),
                None => Some("the server ended the stream".into()),
            },
            _ = tokio::time::sleep_until(last_answer + ANSWER_TIMEOUT), if expected < next => {
                Some(format!("no answer from the server for {} s", ANSWER_TIMEOUT.as_secs()))
            }
        };
        let Some(cause) = dropped else { continue };
        // A frame whose send failed may or may not have left: it counts as in flight.
        let mut event = Interruption::new(0, cause, start, expected, next);
        bar.inc(event.lost_in_flight);
        expected = next;
        if !args.reconnect {
            let e = format!(
                "{}; {} frames were sent without an answer (--reconnect opens a new session and goes on)",
                event.cause, event.lost_in_flight
            );
            event.failed = Some("--reconnect was not given".into());
            run.interruptions.push(event);
            return Err(e.into());
        }
        if expected >= n {
            run.interruptions.push(event);
            break;
        }
        let dropped_at = Instant::now();
        let deadline = dropped_at + Duration::from_secs_f64(args.reconnect_timeout);
        let reopened = match reconnect::reopen(endpoint, calibration, deadline).await {
            Ok((mut new, attempts)) => match args.estimator {
                Some(e) => configure(&mut new, e).await.map(|()| (new, attempts)),
                None => Ok((new, attempts)),
            },
            Err(e) => Err(e.into()),
        };
        match reopened {
            Ok((new, attempts)) => {
                let now = Instant::now();
                event.attempts = attempts;
                event.reopen_ms = Some((now - dropped_at).as_secs_f64() * 1000.0);
                ws = new;
                waiting = Some((run.interruptions.len(), last_answer));
                last_answer = now;
                run.interruptions.push(event);
                pace.reset();
            }
            Err(e) => {
                event.failed = Some(e.to_string());
                run.interruptions.push(event);
                return Err(format!("the stream dropped and no new session opened: {e}").into());
            }
        }
    }
    let _ = tokio::time::timeout(
        Duration::from_secs(2),
        ws.close(Some(client::normal_close())),
    )
    .await;
    Ok(())
}

/// A recording file as segments: per motion and trial (JSON) or one segment (CSV).
fn read_file(path: &Path) -> Result<Vec<Segment>, CliError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let is_json = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
        || text.trim_start().starts_with('{');
    if is_json {
        let rec: Recording = serde_json::from_str(&text)
            .map_err(|e| format!("{} is not a recording: {e}", path.display()))?;
        let mut out = Vec::new();
        for (motion, trials) in &rec.motions {
            for (k, trial) in trials.iter().enumerate() {
                out.push(Segment {
                    name: format!("{motion}#{}", k + 1),
                    frames: trial.0.iter().map(|f| f.s).collect(),
                    truth: Some(trial.0.iter().map(|f| f.angles).collect()),
                });
            }
        }
        if out.is_empty() {
            return Err(format!("{} holds no trials", path.display()).into());
        }
        Ok(out)
    } else {
        Ok(vec![Segment {
            name: path.display().to_string(),
            frames: parse_csv(&text).map_err(|e| format!("{}: {e}", path.display()))?,
            truth: None,
        }])
    }
}

/// One frame of 5 numbers per line, comma-separated; blank lines and `#` comments are
/// skipped, and a first line that is not numbers is taken as a header.
fn parse_csv(text: &str) -> Result<Vec<Sensors>, String> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let values: Result<Vec<f64>, _> = cells.iter().map(|c| c.parse::<f64>()).collect();
        let values = match values {
            Ok(v) => v,
            Err(_) if out.is_empty() && n == 0 => continue,
            Err(e) => return Err(format!("line {}: {e}", n + 1)),
        };
        if values.len() != 5 {
            return Err(format!(
                "line {}: expected 5 sensor values, got {}",
                n + 1,
                values.len()
            ));
        }
        if values.iter().any(|v| !v.is_finite()) {
            return Err(format!("line {}: a value is not a finite number", n + 1));
        }
        out.push(Sensors::from_column_slice(&values));
    }
    if out.is_empty() {
        return Err("no frames".into());
    }
    Ok(out)
}

/// Calibrates a simulated user on the server and prepares its motions with the truth.
async fn simulated(
    endpoint: &Endpoint,
    args: &ReplayArgs,
) -> Result<(String, Vec<Segment>), CliError> {
    let http = endpoint
        .http_client()
        .timeout(Duration::from_secs(30))
        .build()?;
    let person = SimPerson::new(args.hand_size, args.seed);
    let fist: Vec<Sensors> = person
        .fist(20, args.seed)
        .into_iter()
        .map(|f| f.s)
        .collect();
    let user = format!("simulated-{}-{}", args.hand_size, args.seed);
    let cal = endpoint
        .create_calibration(&http, &client::calibration_body(&user, &fist, args.mode))
        .await?;
    eprintln!(
        "calibrated {user} (true hand size {:.2} cm, estimated {:.2} cm): calibration {}",
        args.hand_size, cal.hand_size_cm, cal.id
    );
    let mut segments = Vec::new();
    for (m_idx, motion) in CANDIDATE_2.iter().chain([&BOTTLE]).enumerate() {
        for k in 0..args.trials.max(1) {
            let trial = person.trial(motion, args.seed * 1000 + (m_idx * 100 + k) as u64);
            segments.push(Segment {
                name: format!("{motion}#{}", k + 1),
                frames: trial.iter().map(|f| f.s).collect(),
                truth: Some(trial.iter().map(|f| f.truth).collect()),
            });
        }
    }
    Ok((cal.id, segments))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_with_header_comments_and_blank_lines() {
        let f = parse_csv("thumb,index,middle,ring,little\n# c\n1,2,3,4,5\n\n6, 7, 8, 9, 10\n")
            .unwrap();
        assert_eq!(f.len(), 2);
        assert_eq!(f[1], Sensors::new(6.0, 7.0, 8.0, 9.0, 10.0));
    }

    #[test]
    fn csv_errors_name_the_line() {
        assert_eq!(
            parse_csv("1,2,3,4,5\n1,2,3\n").unwrap_err(),
            "line 2: expected 5 sensor values, got 3"
        );
        assert!(
            parse_csv("1,2,3,4,5\n1,x,3,4,5\n")
                .unwrap_err()
                .starts_with("line 2")
        );
        assert!(parse_csv("1,2,3,4,inf\n").is_err());
        assert_eq!(parse_csv("# nothing\n").unwrap_err(), "no frames");
    }

    #[test]
    fn estimator_names() {
        assert_eq!(parse_estimator("euclidean"), Ok(EstimatorKind::Euclidean));
        assert!(parse_estimator("fast").is_err());
    }
}
