//! `handfit load`: many concurrent streaming sessions against a server, one task per
//! session, each sending frames at a fixed rate; reports throughput, latency
//! percentiles and every dropped, reordered or failed frame, and exits non-zero on any.
//! `--idle` instead opens idle sessions and reports the server's resident memory per
//! session (from `process_resident_memory_bytes` in `/metrics`).
use super::CliError;
use crate::sim::{CANDIDATE_2, SimPerson};
use crate::ws::client::{self, ClientStream, Endpoint};
use crate::ws::protocol;
use futures_util::{SinkExt, StreamExt};
use serde::Deserialize;
use std::borrow::Cow;
use std::sync::Arc;
use std::time::Duration;
use tokio::time::{Instant, MissedTickBehavior};
use tokio_tungstenite::tungstenite::Message;

#[derive(Debug, clap::Args)]
pub struct LoadArgs {
    /// The server, `http://HOST:PORT` or `ws://HOST:PORT`.
    #[arg(long, default_value = "http://127.0.0.1:8080")]
    pub url: String,
    /// Stream to this calibration; without it one is created from a simulated fist
    /// (the server needs at least two base persons).
    #[arg(long)]
    pub calibration: Option<String>,
    /// Concurrent sessions.
    #[arg(long, default_value_t = 100)]
    pub sessions: usize,
    /// Frames per second per session.
    #[arg(long, default_value_t = 75.0)]
    pub rate: f64,
    /// How long each session sends (or, with `--idle`, stays open).
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Open idle sessions and report the server's resident memory per session.
    #[arg(long)]
    pub idle: bool,
    /// Fail (exit non-zero) when p99 latency exceeds this many milliseconds.
    #[arg(long)]
    pub max_p99_ms: Option<f64>,
    /// A client token (needed when the server sets HANDFIT_CLIENT_TOKENS).
    #[arg(long, env = "HANDFIT_CLIENT_TOKEN")]
    pub token: Option<String>,
    /// Hand size of the simulated user when a calibration is created.
    #[arg(long, default_value_t = 19.0)]
    pub hand_size: f64,
    /// Connections opened at once while setting up.
    #[arg(long, default_value_t = 32)]
    pub connect_parallelism: usize,
}

/// What one session saw.
#[derive(Debug, Default)]
struct SessionStats {
    sent: u64,
    answered: u64,
    /// Answers whose seq skipped ahead of the next expected one (frames missing).
    skipped: u64,
    /// Answers whose seq was below the next expected one.
    reordered: u64,
    /// Error frames, or frames left unanswered because the session broke.
    failed: u64,
    /// Latency of each answer, microseconds.
    latencies_us: Vec<u32>,
    /// Why the session broke, if it did.
    broken: Option<String>,
}

/// The server's answer as far as the load tool reads it (angles and ratios skipped).
#[derive(Deserialize)]
struct Answer<'a> {
    #[serde(rename = "type", borrow, default)]
    kind: Option<Cow<'a, str>>,
    seq: Option<u64>,
    t: Option<u64>,
    #[serde(borrow, default)]
    detail: Option<Cow<'a, str>>,
}

pub async fn run(args: LoadArgs) -> Result<(), CliError> {
    if args.sessions == 0 || !(args.rate > 0.0 && args.rate.is_finite()) || args.seconds <= 0.0 {
        return Err("--sessions, --rate and --seconds must be positive".into());
    }
    let endpoint = Endpoint::parse(&args.url, args.token.clone())?;
    let http = reqwest::Client::builder()
        .timeout(Duration::from_secs(30))
        .build()?;
    let person = SimPerson::new(args.hand_size, 1);
    let calibration = match &args.calibration {
        Some(id) => id.clone(),
        None => {
            let fist: Vec<_> = person.fist(20, 1).into_iter().map(|f| f.s).collect();
            let c = endpoint
                .create_calibration(&http, &client::calibration_body("load-test", &fist))
                .await?;
            eprintln!(
                "created calibration {} (estimated hand size {:.2} cm)",
                c.id, c.hand_size_cm
            );
            c.id
        }
    };

    let baseline = if args.idle {
        Some(endpoint.server_memory(&http).await?)
    } else {
        None
    };

    eprintln!("opening {} sessions ...", args.sessions);
    let sockets = open_all(&endpoint, &calibration, &args).await?;

    if let Some((rss_before, _)) = baseline {
        return idle(&endpoint, &http, sockets, rss_before, &args).await;
    }

    // Frames of the four representative motions, cycled by every session.
    let mut frames: Vec<[f64; 5]> = Vec::new();
    for (k, m) in CANDIDATE_2.iter().enumerate() {
        frames.extend(
            person
                .trial(m, 100 + k as u64)
                .iter()
                .map(|f| <[f64; 5]>::from(f.s)),
        );
    }
    let frames = Arc::new(frames);
    let period = Duration::from_secs_f64(1.0 / args.rate);
    let duration = Duration::from_secs_f64(args.seconds);
    let n = sockets.len();
    let origin = Instant::now();
    let start = origin + Duration::from_millis(200);
    let mut tasks = tokio::task::JoinSet::new();
    for (i, ws) in sockets.into_iter().enumerate() {
        // Spread the sessions over one period so they do not all send at once.
        let offset = period.mul_f64(i as f64 / n as f64);
        let frames = frames.clone();
        tasks.spawn(drive(
            ws,
            frames,
            i,
            start + offset,
            period,
            duration,
            origin,
        ));
    }
    let bar =
        indicatif::ProgressBar::new(args.seconds.ceil() as u64).with_message("seconds of load");
    let ticker = tokio::spawn({
        let bar = bar.clone();
        async move {
            let mut t = tokio::time::interval(Duration::from_secs(1));
            loop {
                t.tick().await;
                bar.inc(1);
            }
        }
    });
    let mut all = Vec::with_capacity(n);
    while let Some(r) = tasks.join_next().await {
        all.push(r?);
    }
    let wall = start.elapsed().as_secs_f64().min(args.seconds + 1.0);
    ticker.abort();
    bar.finish_and_clear();
    report(&all, &args, wall)
}

/// Connects every session before the clock starts, a few at a time.
async fn open_all(
    endpoint: &Endpoint,
    calibration: &str,
    args: &LoadArgs,
) -> Result<Vec<ClientStream>, CliError> {
    let sem = Arc::new(tokio::sync::Semaphore::new(args.connect_parallelism.max(1)));
    let mut set = tokio::task::JoinSet::new();
    for _ in 0..args.sessions {
        let sem = sem.clone();
        let endpoint = endpoint.clone();
        let calibration = calibration.to_string();
        set.spawn(async move {
            let _permit = sem.acquire_owned().await;
            endpoint.connect(&calibration).await
        });
    }
    let mut out = Vec::with_capacity(args.sessions);
    while let Some(r) = set.join_next().await {
        out.push(r??);
    }
    Ok(out)
}

async fn drive(
    mut ws: ClientStream,
    frames: Arc<Vec<[f64; 5]>>,
    index: usize,
    start: Instant,
    period: Duration,
    duration: Duration,
    origin: Instant,
) -> SessionStats {
    let mut st = SessionStats {
        latencies_us: Vec::with_capacity(
            (duration.as_secs_f64() / period.as_secs_f64()) as usize + 8,
        ),
        ..SessionStats::default()
    };
    let mut tick = tokio::time::interval_at(start, period);
    // A late client sends the frames it owes: the rate stays the one asked for.
    tick.set_missed_tick_behavior(MissedTickBehavior::Burst);
    let end = start + duration;
    let mut expected: u64 = 0;
    let mut sending = true;
    let mut buf = Vec::with_capacity(128);
    let drain = tokio::time::sleep(Duration::from_secs(3600));
    tokio::pin!(drain);
    loop {
        tokio::select! {
            at = tick.tick(), if sending => {
                if at >= end {
                    sending = false;
                    drain.as_mut().reset(Instant::now() + Duration::from_secs(5));
                    if st.answered >= st.sent { break; }
                    continue;
                }
                let s = frames[(index + st.sent as usize) % frames.len()];
                let t = origin.elapsed().as_micros() as u64;
                protocol::write_client_frame(&mut buf, st.sent, &s.into(), Some(t));
                let text = String::from_utf8(std::mem::take(&mut buf)).expect("serde_json writes UTF-8");
                if let Err(e) = ws.send(Message::text(text)).await {
                    st.broken = Some(format!("send failed: {e}"));
                    break;
                }
                st.sent += 1;
            }
            m = ws.next() => {
                match m {
                    Some(Ok(Message::Text(text))) => {
                        let now_us = origin.elapsed().as_micros() as u64;
                        match serde_json::from_str::<Answer>(text.as_str()) {
                            Ok(a) if a.kind.is_none() => {
                                let seq = a.seq.unwrap_or(u64::MAX);
                                if seq == expected {
                                    expected += 1;
                                } else if seq > expected && seq < st.sent {
                                    st.skipped += seq - expected;
                                    expected = seq + 1;
                                } else {
                                    st.reordered += 1;
                                }
                                st.answered += 1;
                                if let Some(t) = a.t {
                                    st.latencies_us.push(now_us.saturating_sub(t).min(u32::MAX as u64) as u32);
                                }
                            }
                            Ok(a) => {
                                st.failed += 1;
                                st.answered += 1;
                                if st.broken.is_none() {
                                    st.broken = Some(format!("error frame: {}", a.detail.unwrap_or_default()));
                                }
                                expected = a.seq.map_or(expected, |s| s + 1);
                            }
                            Err(e) => {
                                st.failed += 1;
                                st.broken = Some(format!("unreadable answer: {e}"));
                            }
                        }
                        if !sending && st.answered >= st.sent { break; }
                    }
                    Some(Ok(Message::Close(f))) => {
                        st.broken = Some(format!("server closed the session: {f:?}"));
                        break;
                    }
                    Some(Ok(_)) => {}
                    Some(Err(e)) => { st.broken = Some(format!("read failed: {e}")); break; }
                    None => { st.broken = Some("connection ended".into()); break; }
                }
            }
            _ = &mut drain, if !sending => {
                st.broken.get_or_insert_with(|| "answers missing 5 s after the last frame".into());
                break;
            }
        }
    }
    // Frames never answered are failures, whatever the cause.
    st.failed += st.sent.saturating_sub(st.answered);
    let _ = tokio::time::timeout(
        Duration::from_secs(2),
        ws.close(Some(client::normal_close())),
    )
    .await;
    st
}

fn percentile(sorted: &[u32], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i] as f64 / 1000.0
}

fn report(all: &[SessionStats], args: &LoadArgs, wall: f64) -> Result<(), CliError> {
    let sent: u64 = all.iter().map(|s| s.sent).sum();
    let answered: u64 = all.iter().map(|s| s.answered).sum();
    let skipped: u64 = all.iter().map(|s| s.skipped).sum();
    let reordered: u64 = all.iter().map(|s| s.reordered).sum();
    let failed: u64 = all.iter().map(|s| s.failed).sum();
    let broken: Vec<&String> = all.iter().filter_map(|s| s.broken.as_ref()).collect();
    let mut lat: Vec<u32> = all
        .iter()
        .flat_map(|s| s.latencies_us.iter().copied())
        .collect();
    lat.sort_unstable();
    let p50 = percentile(&lat, 0.50);
    let p99 = percentile(&lat, 0.99);
    let max = lat.last().map_or(f64::NAN, |v| *v as f64 / 1000.0);
    println!(
        "sessions {} x {} Hz for {} s",
        all.len(),
        args.rate,
        args.seconds
    );
    println!(
        "frames sent {sent}, answered {answered}, {:.0} frames/s (target {:.0})",
        answered as f64 / wall,
        all.len() as f64 * args.rate
    );
    println!("latency ms: p50 {p50:.3}, p99 {p99:.3}, max {max:.3}");
    println!(
        "dropped {skipped}, reordered {reordered}, failed {failed}, broken sessions {}",
        broken.len()
    );
    if let Some(first) = broken.first() {
        println!("first problem: {first}");
    }
    let mut problems = Vec::new();
    if skipped + reordered + failed > 0 || !broken.is_empty() {
        problems.push("some frames were dropped, reordered or failed".to_string());
    }
    if let Some(limit) = args.max_p99_ms
        && (p99.is_nan() || p99 > limit)
    {
        problems.push(format!("p99 latency {p99:.3} ms is over {limit} ms"));
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems.join("; ").into())
    }
}

async fn idle(
    endpoint: &Endpoint,
    http: &reqwest::Client,
    sockets: Vec<ClientStream>,
    rss_before: f64,
    args: &LoadArgs,
) -> Result<(), CliError> {
    let n = sockets.len();
    let hold = Duration::from_secs_f64(args.seconds);
    let stop = tokio_util::sync::CancellationToken::new();
    let mut tasks = tokio::task::JoinSet::new();
    for mut ws in sockets {
        let stop = stop.clone();
        // Reading keeps answering the server's pings, so it keeps the session.
        tasks.spawn(async move {
            loop {
                tokio::select! {
                    m = ws.next() => match m {
                        Some(Ok(Message::Close(_))) | Some(Err(_)) | None => return false,
                        _ => {}
                    },
                    _ = stop.cancelled() => break,
                }
            }
            let _ = tokio::time::timeout(
                Duration::from_secs(2),
                ws.close(Some(client::normal_close())),
            )
            .await;
            true
        });
    }
    tokio::time::sleep(hold).await;
    let measured = endpoint.server_memory(http).await;
    stop.cancel();
    let mut lost = 0;
    while let Some(r) = tasks.join_next().await {
        if !r? {
            lost += 1;
        }
    }
    let (rss_after, open) = measured?;
    let per = (rss_after - rss_before) / n as f64;
    println!(
        "idle sessions {n} (server reports {} open)",
        open.map_or("?".into(), |o| o.to_string())
    );
    println!(
        "server resident memory: {:.1} MiB before, {:.1} MiB with the sessions open",
        rss_before / 1048576.0,
        rss_after / 1048576.0
    );
    println!("per idle session: {:.1} KiB", per / 1024.0);
    if lost > 0 {
        return Err(format!("{lost} idle sessions were closed before the end").into());
    }
    Ok(())
}
