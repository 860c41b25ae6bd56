//! `handfit replay`: streams a recording (JSON, as posted to `/v1/base-persons`, or CSV
//! with one frame of 5 numbers per line) to a calibration and prints every answer as a
//! JSON line; with `--simulate`, makes a simulated user, calibrates it on the server from
//! its fist, streams its motions and reports the joint-angle error against the truth.
use super::CliError;
use crate::estimation::{EstimatorKind, JointAngles, Recording, Sensors};
use crate::sim::{BOTTLE, CANDIDATE_2, SimPerson};
use crate::ws::client::{self, ClientStream, Endpoint};
use crate::ws::protocol::{self, ServerFrame};
use futures_util::{SinkExt, StreamExt};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;
use tokio_tungstenite::tungstenite::Message;

#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The server, `ws://HOST:PORT` or `http://HOST:PORT`.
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
    /// `likelihood` (default) or `euclidean`.
    #[arg(long, value_parser = parse_estimator)]
    pub estimator: Option<EstimatorKind>,
    /// Frames in flight before waiting for answers.
    #[arg(long, default_value_t = 32)]
    pub window: usize,
    /// Print only the summary, not every answer.
    #[arg(long)]
    pub quiet: bool,
    /// A client token (needed when the server sets HANDFIT_CLIENT_TOKENS).
    #[arg(long, env = "HANDFIT_CLIENT_TOKEN")]
    pub token: Option<String>,
}

fn parse_estimator(s: &str) -> Result<EstimatorKind, String> {
    serde_json::from_value(serde_json::Value::String(s.to_string()))
        .map_err(|_| format!("unknown estimator {s:?}: likelihood or euclidean"))
}

/// One group of frames streamed together, with the angles they should give if known.
struct Segment {
    name: String,
    frames: Vec<Sensors>,
    truth: Option<Vec<JointAngles>>,
}

pub async fn run(args: ReplayArgs) -> Result<(), CliError> {
    let endpoint = Endpoint::parse(&args.url, args.token.clone())?;
    let (calibration, segments) = if args.simulate {
        simulated(&endpoint, &args).await?
    } else {
        let file = args.file.as_deref().expect("clap requires FILE");
        let cal = args
            .calibration
            .clone()
            .expect("clap requires --calibration");
        (cal, read_file(file)?)
    };
    let mut ws = endpoint.connect(&calibration).await?;
    if let Some(e) = args.estimator {
        configure(&mut ws, e).await?;
    }
    let total: usize = segments.iter().map(|s| s.frames.len()).sum();
    let bar = indicatif::ProgressBar::new(total as u64).with_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames {msg}")
            .expect("valid template"),
    );
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let mut seq = 0u64;
    let mut errors_total = (0.0, 0usize);
    let mut refused = 0usize;
    let mut summary = Vec::new();
    for seg in &segments {
        bar.set_message(seg.name.clone());
        let answers = stream(&mut ws, &seg.frames, &mut seq, args.window.max(1), &bar).await?;
        let mut err = (0.0, 0usize);
        for (i, a) in answers.iter().enumerate() {
            if !args.quiet {
                writeln!(
                    out,
                    "{}",
                    serde_json::to_string(&answer_json(&seg.name, a))?
                )?;
            }
            match (&a.angles, &seg.truth) {
                (Some(angles), Some(truth)) => {
                    let t = &truth[i];
                    for (f, row) in angles.iter().enumerate() {
                        for (j, v) in row.iter().enumerate() {
                            err.0 += (v - t[(f, j)]).abs();
                            err.1 += 1;
                        }
                    }
                }
                (None, _) => refused += 1,
                _ => {}
            }
        }
        if err.1 > 0 {
            summary.push((seg.name.clone(), err.0 / err.1 as f64, seg.frames.len()));
            errors_total.0 += err.0;
            errors_total.1 += err.1;
        }
    }
    out.flush()?;
    bar.finish_and_clear();
    let _ = tokio::time::timeout(
        Duration::from_secs(2),
        ws.close(Some(client::normal_close())),
    )
    .await;
    eprintln!("{total} frames streamed to calibration {calibration}, {refused} refused");
    if !summary.is_empty() {
        eprintln!("mean absolute joint-angle error (degrees):");
        for (name, e, n) in &summary {
            eprintln!("  {name:<24} {e:6.2}  ({n} frames)");
        }
        eprintln!(
            "  {:<24} {:6.2}",
            "all",
            errors_total.0 / errors_total.1 as f64
        );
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

async fn next_answer(ws: &mut ClientStream) -> Result<ServerFrame, CliError> {
    loop {
        match tokio::time::timeout(Duration::from_secs(30), ws.next()).await {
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

/// Streams frames with at most `window` unanswered; answers come back in order.
async fn stream(
    ws: &mut ClientStream,
    frames: &[Sensors],
    seq: &mut u64,
    window: usize,
    bar: &indicatif::ProgressBar,
) -> Result<Vec<ServerFrame>, CliError> {
    let first = *seq;
    let mut answers = Vec::with_capacity(frames.len());
    let mut sent = 0;
    let mut buf = Vec::new();
    while answers.len() < frames.len() {
        while sent < frames.len() && sent - answers.len() < window {
            protocol::write_client_frame(&mut buf, *seq, &frames[sent], None);
            ws.send(Message::text(String::from_utf8(buf.clone())?))
                .await?;
            *seq += 1;
            sent += 1;
        }
        let a = next_answer(ws).await?;
        let want = first + answers.len() as u64;
        if a.seq != Some(want) {
            return Err(format!("answer out of order: expected seq {want}, got {a:?}").into());
        }
        answers.push(a);
        bar.inc(1);
    }
    Ok(answers)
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
    let http = reqwest::Client::builder()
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
        .create_calibration(&http, &client::calibration_body(&user, &fist))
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
