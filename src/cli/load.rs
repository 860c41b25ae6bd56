//! `handfit load`: many concurrent streaming sessions against a server, one task per
//! session, each sending frames at a fixed rate; reports throughput, latency
//! percentiles and every dropped, reordered or failed frame, and exits non-zero on any.
//! `--idle` instead opens idle sessions and reports the server's resident memory per
//! session (from `process_resident_memory_bytes` in `/metrics`).
//!
//! With `--reconnect` a session that drops (its replica stopped or died, the connection
//! broke) is opened again on the same calibration and goes on from the next frame; the
//! frames in flight at the drop are reported as lost in flight, each drop with how long
//! the answers stopped ([`crate::client::reconnect`]), and they do not fail the run.
use super::CliError;
use crate::client::reconnect::{self, Interruption, Summary};
use crate::client::{self, Answer, ClientStream, Endpoint, close_text};
use crate::sim::{CANDIDATE_2, SimPerson};
use crate::ws::protocol;
use futures_util::{SinkExt, StreamExt};
use serde::Serialize;
use std::sync::Arc;
use std::time::Duration;
use tokio::time::{Instant, MissedTickBehavior};
use tokio_tungstenite::tungstenite::Message;

#[derive(Debug, clap::Args)]
pub struct LoadArgs {
    /// The server, `http://HOST:PORT` or `ws://HOST:PORT` (`https://` or `wss://` for
    /// one with TLS).
    #[arg(long, default_value = "http://127.0.0.1:8080")]
    pub url: String,
    /// Stream to this calibration; without it one is created from a simulated fist
    /// (the server needs at least two base persons).
    #[arg(long)]
    pub calibration: Option<String>,
    /// Concurrent sessions.
    #[arg(long, default_value_t = 100)]
    pub sessions: usize,
    /// Frames per second per session (a server closes a session past its
    /// `--ws-max-frame-rate`, 1000 by default, with 4029).
    #[arg(long, default_value_t = 75.0)]
    pub rate: f64,
    /// How long each session sends (or, with `--idle`, stays open).
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Open idle sessions and report the server's resident memory per session.
    #[arg(long, conflicts_with = "reconnect")]
    pub idle: bool,
    /// When a session drops, open a new one on the same calibration and go on from the
    /// next frame; the frames in flight at the drop are reported, not failed.
    #[arg(long)]
    pub reconnect: bool,
    /// With `--reconnect`: fail when the answers of a session stop for longer than
    /// this many milliseconds at a drop.
    #[arg(long, requires = "reconnect")]
    pub max_gap_ms: Option<f64>,
    /// Fail (exit non-zero) when p99 latency exceeds this many milliseconds.
    #[arg(long)]
    pub max_p99_ms: Option<f64>,
    /// Print the report as one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// A client token (needed when the server sets HANDFIT_CLIENT_TOKENS).
    #[arg(long, env = "HANDFIT_CLIENT_TOKEN")]
    pub token: Option<String>,
    /// For an https:// or wss:// server: a PEM file of CA certificates (or the
    /// server's self-signed certificate) to trust besides the built-in Mozilla roots.
    #[arg(long, env = "HANDFIT_CA_FILE", value_name = "FILE")]
    pub ca_file: Option<std::path::PathBuf>,
    /// How the simulated user is calibrated when a calibration is created.
    #[arg(long, value_enum, default_value_t, conflicts_with = "calibration")]
    pub mode: client::SimulatedMode,
    /// Hand size of the simulated user when a calibration is created.
    #[arg(long, default_value_t = 19.0)]
    pub hand_size: f64,
    /// Connections opened at once while setting up.
    #[arg(long, default_value_t = 32)]
    pub connect_parallelism: usize,
    /// Keep the calibration this run creates (without `--calibration`); by default it
    /// is deleted at the end.
    #[arg(long)]
    pub keep_calibration: bool,
}

/// With `--reconnect`, a session with frames in flight and no answer for this long is
/// taken as dropped (a connection that hangs without breaking).
const STALL: Duration = Duration::from_secs(5);

/// After the last frame, answers still missing this long later are failures.
const DRAIN: Duration = Duration::from_secs(5);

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
    /// With `--reconnect`: frames sent on a session that dropped before answering them.
    lost_in_flight: u64,
    /// Latency of each answer, microseconds.
    latencies_us: Vec<u32>,
    /// Why the session broke, if it did (with `--reconnect`: could not go on).
    broken: Option<String>,
    /// With `--reconnect`: every drop and what followed.
    interruptions: Vec<Interruption>,
}

pub async fn run(args: LoadArgs) -> Result<(), CliError> {
    if args.sessions == 0 || !(args.rate > 0.0 && args.rate.is_finite()) || args.seconds <= 0.0 {
        return Err("--sessions, --rate and --seconds must be positive".into());
    }
    let endpoint =
        Endpoint::parse(&args.url, args.token.clone())?.with_ca_file(args.ca_file.as_deref())?;
    let http = endpoint
        .http_client()
        .timeout(Duration::from_secs(30))
        .build()?;
    let person = SimPerson::new(args.hand_size, 1);
    let (calibration, created) = match &args.calibration {
        Some(id) => (id.clone(), false),
        None => {
            let fist: Vec<_> = person.fist(20, 1).into_iter().map(|f| f.s).collect();
            let c = endpoint
                .create_calibration(
                    &http,
                    &client::calibration_body("load-test", &fist, args.mode),
                )
                .await?;
            eprintln!(
                "created calibration {} (estimated hand size {:.2} cm)",
                c.id, c.hand_size_cm
            );
            (c.id, true)
        }
    };
    let result = load(&endpoint, &http, &person, &calibration, &args).await;
    if created && !args.keep_calibration {
        endpoint.delete_calibration(&http, &calibration).await?;
        eprintln!("deleted calibration {calibration} (--keep-calibration keeps it)");
    }
    result
}

/// What every session task shares.
struct Plan {
    endpoint: Endpoint,
    calibration: String,
    /// Frames of the four representative motions, cycled by every session.
    frames: Vec<[f64; 5]>,
    period: Duration,
    duration: Duration,
    /// Latencies are measured against this clock (echoed in `t`).
    origin: Instant,
    reconnect: bool,
}

/// The run itself, on a calibration that exists.
async fn load(
    endpoint: &Endpoint,
    http: &reqwest::Client,
    person: &SimPerson,
    calibration: &str,
    args: &LoadArgs,
) -> Result<(), CliError> {
    let baseline = if args.idle {
        Some(endpoint.server_memory(http).await?)
    } else {
        None
    };

    eprintln!("opening {} sessions ...", args.sessions);
    let sockets = open_all(endpoint, calibration, args).await?;

    if let Some((rss_before, _)) = baseline {
        return idle(endpoint, http, sockets, rss_before, args).await;
    }

    let mut frames: Vec<[f64; 5]> = Vec::new();
    for (k, m) in CANDIDATE_2.iter().enumerate() {
        frames.extend(
            person
                .trial(m, 100 + k as u64)
                .iter()
                .map(|f| <[f64; 5]>::from(f.s)),
        );
    }
    let origin = Instant::now();
    let plan = Arc::new(Plan {
        endpoint: endpoint.clone(),
        calibration: calibration.to_string(),
        frames,
        period: Duration::from_secs_f64(1.0 / args.rate),
        duration: Duration::from_secs_f64(args.seconds),
        origin,
        reconnect: args.reconnect,
    });
    let n = sockets.len();
    let start = origin + Duration::from_millis(200);
    let mut tasks = tokio::task::JoinSet::new();
    for (i, ws) in sockets.into_iter().enumerate() {
        // Spread the sessions over one period so they do not all send at once.
        let offset = plan.period.mul_f64(i as f64 / n as f64);
        tasks.spawn(drive(plan.clone(), ws, i, start + offset));
    }
    let bar = if args.json {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(args.seconds.ceil() as u64).with_message("seconds of load")
    };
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
    report(&all, args, wall)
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

/// What one event of a session's loop led to.
enum Step {
    /// Go on.
    Continue,
    /// The session is over: every frame sent and answered, or the drain ran out.
    Done,
    /// The session dropped, for this reason.
    Dropped(String),
}

/// One session's bookkeeping, apart from its socket and timers, so that each event
/// of [`drive`]'s loop is a method of its own.
struct Driver<'p> {
    plan: &'p Plan,
    index: usize,
    st: SessionStats,
    /// The next seq expected back on this session; every frame from it up to `sent` is
    /// in flight (answers come in order).
    expected: u64,
    sending: bool,
    /// The last answer (or the session's opening), for the stall check and the gap.
    last_answer: Instant,
    /// The drop whose new session has not answered yet, and the last answer before it.
    waiting: Option<(usize, Instant)>,
    buf: Vec<u8>,
}

impl Driver<'_> {
    fn all_answered(&self) -> bool {
        self.expected >= self.st.sent
    }

    /// A tick of the send schedule: at the end, stop sending and start the drain; with
    /// `--reconnect`, drop a session that stopped answering; otherwise send a frame.
    async fn on_tick(
        &mut self,
        at: Instant,
        end: Instant,
        ws: &mut ClientStream,
        drain: std::pin::Pin<&mut tokio::time::Sleep>,
    ) -> Step {
        if at >= end {
            self.sending = false;
            drain.reset(Instant::now() + DRAIN);
            return if self.all_answered() {
                Step::Done
            } else {
                Step::Continue
            };
        }
        if self.plan.reconnect && !self.all_answered() && self.last_answer.elapsed() > STALL {
            return Step::Dropped(format!("no answer for {} s", STALL.as_secs()));
        }
        let frames = &self.plan.frames;
        let s = frames[(self.index + self.st.sent as usize) % frames.len()];
        let t = self.plan.origin.elapsed().as_micros() as u64;
        protocol::write_client_frame(&mut self.buf, self.st.sent, &s.into(), Some(t), None);
        let text =
            String::from_utf8(std::mem::take(&mut self.buf)).expect("serde_json writes UTF-8");
        // A frame whose send failed may or may not have left: it counts as sent, so in
        // flight.
        self.st.sent += 1;
        match ws.send(Message::text(text)).await {
            Ok(()) => Step::Continue,
            Err(e) => Step::Dropped(format!("send failed: {e}")),
        }
    }

    /// What the socket gave.
    fn on_message(
        &mut self,
        m: Option<Result<Message, tokio_tungstenite::tungstenite::Error>>,
    ) -> Step {
        match m {
            Some(Ok(Message::Text(text))) => {
                self.on_answer(text.as_str());
                if !self.sending && self.all_answered() {
                    Step::Done
                } else {
                    Step::Continue
                }
            }
            Some(Ok(Message::Close(f))) => Step::Dropped(close_text(&f)),
            Some(Ok(_)) => Step::Continue,
            Some(Err(e)) => Step::Dropped(format!("read failed: {e}")),
            None => Step::Dropped("connection ended".into()),
        }
    }

    /// An answer: its latency, and whether its seq is the one expected.
    fn on_answer(&mut self, text: &str) {
        let now = Instant::now();
        let now_us = (now - self.plan.origin).as_micros() as u64;
        self.last_answer = now;
        let st = &mut self.st;
        if let Some((i, before)) = self.waiting.take() {
            st.interruptions[i].gap_ms = Some(ms(now - before));
        }
        match serde_json::from_str::<Answer>(text) {
            Ok(a) if a.kind.is_none() => {
                let seq = a.seq.unwrap_or(u64::MAX);
                if seq == self.expected {
                    self.expected += 1;
                } else if seq > self.expected && seq < st.sent {
                    st.skipped += seq - self.expected;
                    self.expected = seq + 1;
                } else {
                    st.reordered += 1;
                }
                st.answered += 1;
                if let Some(t) = a.t {
                    st.latencies_us
                        .push(now_us.saturating_sub(t).min(u32::MAX as u64) as u32);
                }
            }
            Ok(a) => {
                st.failed += 1;
                st.answered += 1;
                if st.broken.is_none() {
                    st.broken = Some(format!("error frame: {}", a.detail.unwrap_or_default()));
                }
                self.expected = a.seq.map_or(self.expected, |s| s + 1);
            }
            Err(e) => {
                st.failed += 1;
                st.broken = Some(format!("unreadable answer: {e}"));
            }
        }
    }

    /// The drain after the last frame ran out with answers still missing.
    fn on_drain(&mut self) -> Step {
        self.st.broken.get_or_insert_with(|| {
            format!("answers missing {} s after the last frame", DRAIN.as_secs())
        });
        Step::Done
    }
}

/// A send schedule at `period` from `at`; a late client sends the frames it owes, so
/// the rate stays the one asked for.
fn schedule(at: Instant, period: Duration) -> tokio::time::Interval {
    let mut tick = tokio::time::interval_at(at, period);
    tick.set_missed_tick_behavior(MissedTickBehavior::Burst);
    tick
}

/// One session: sends at the plan's rate until its time is up, reads the answers, and
/// with `--reconnect` opens a new session when this one drops.
async fn drive(
    plan: Arc<Plan>,
    mut ws: ClientStream,
    index: usize,
    start: Instant,
) -> SessionStats {
    let period = plan.period;
    let mut d = Driver {
        plan: &plan,
        index,
        st: SessionStats {
            latencies_us: Vec::with_capacity(
                (plan.duration.as_secs_f64() / period.as_secs_f64()) as usize + 8,
            ),
            ..SessionStats::default()
        },
        expected: 0,
        sending: true,
        last_answer: start,
        waiting: None,
        buf: Vec::with_capacity(128),
    };
    let mut tick = schedule(start, period);
    let end = start + plan.duration;
    let drain = tokio::time::sleep(Duration::from_secs(3600));
    tokio::pin!(drain);
    loop {
        let step = tokio::select! {
            at = tick.tick(), if d.sending => d.on_tick(at, end, &mut ws, drain.as_mut()).await,
            m = ws.next() => d.on_message(m),
            _ = &mut drain, if !d.sending => d.on_drain(),
        };
        let cause = match step {
            Step::Continue => continue,
            Step::Done => break,
            Step::Dropped(cause) => cause,
        };
        if !plan.reconnect {
            d.st.broken = Some(cause);
            break;
        }
        match reopen_after(&mut d, cause, start, end).await {
            Some((new, at)) => {
                ws = new;
                // Go on from the next frame, on a fresh schedule: the frames due while
                // no session was open are not owed.
                tick = schedule(at, period);
            }
            None => break,
        }
    }
    let mut st = d.st;
    // Frames never answered are failures, whatever the cause, but for those lost in
    // flight at a drop (reported as such).
    st.failed += st
        .sent
        .saturating_sub(st.answered + st.skipped + st.lost_in_flight);
    let _ = tokio::time::timeout(
        Duration::from_secs(2),
        ws.close(Some(client::normal_close())),
    )
    .await;
    st
}

/// With `--reconnect`, after a drop for `cause`: records the interruption and opens a
/// new session on the same calibration, answering it and when it opened; `None` when
/// the session cannot go on (the last frame was already sent, or it did not reopen).
async fn reopen_after(
    d: &mut Driver<'_>,
    cause: String,
    start: Instant,
    end: Instant,
) -> Option<(ClientStream, Instant)> {
    let plan = d.plan;
    let mut event = Interruption::new(d.index, cause, plan.origin, d.expected, d.st.sent);
    d.st.lost_in_flight += event.lost_in_flight;
    if !d.sending {
        // The last frame was sent: only its answers were lost, nothing to go on with.
        d.st.interruptions.push(event);
        return None;
    }
    let dropped_at = Instant::now();
    // Until the end of the run, and a little past it for a drop just before.
    let deadline = end.max(dropped_at + Duration::from_secs(5));
    match reconnect::reopen(&plan.endpoint, &plan.calibration, deadline).await {
        Ok((new, attempts)) => {
            let now = Instant::now();
            event.attempts = attempts;
            event.reopen_ms = Some(ms(now - dropped_at));
            event.not_sent = due_between(start, plan.period, dropped_at, now.min(end));
            d.expected = d.st.sent;
            d.waiting = Some((d.st.interruptions.len(), d.last_answer));
            d.last_answer = now;
            d.st.interruptions.push(event);
            Some((new, now))
        }
        Err(e) => {
            event.failed = Some(e.to_string());
            d.st.broken = Some(format!("not reopened after a drop: {e}"));
            d.st.interruptions.push(event);
            None
        }
    }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1000.0
}

/// How many ticks of the schedule `start + k * period` fall in `(from, to]`.
fn due_between(start: Instant, period: Duration, from: Instant, to: Instant) -> u64 {
    let ticks = |t: Instant| {
        (t.saturating_duration_since(start).as_secs_f64() / period.as_secs_f64()).floor() as u64
    };
    ticks(to).saturating_sub(ticks(from))
}

fn percentile(sorted: &[u32], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i] as f64 / 1000.0
}

/// The run's figures, as printed (text, or JSON with `--json`).
#[derive(Debug, Serialize)]
struct Report<'a> {
    sessions: usize,
    rate: f64,
    seconds: f64,
    sent: u64,
    answered: u64,
    frames_per_s: f64,
    /// p50, p99 and max latency, ms (`null` without answers).
    latency_ms: [Option<f64>; 3],
    dropped: u64,
    reordered: u64,
    failed: u64,
    broken_sessions: usize,
    first_problem: Option<&'a str>,
    /// With `--reconnect`.
    reconnects: Option<Summary>,
    interruptions: Vec<&'a Interruption>,
    problems: Vec<String>,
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
    let mut interruptions: Vec<&Interruption> =
        all.iter().flat_map(|s| s.interruptions.iter()).collect();
    interruptions.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
    let owned: Vec<Interruption> = interruptions.iter().map(|i| (*i).clone()).collect();
    let summary = args.reconnect.then(|| Summary::of(&owned));

    let mut problems = Vec::new();
    if skipped + reordered + failed > 0 || !broken.is_empty() {
        problems.push("some frames were dropped, reordered or failed".to_string());
    }
    if let Some(limit) = args.max_p99_ms
        && (p99.is_nan() || p99 > limit)
    {
        problems.push(format!("p99 latency {p99:.3} ms is over {limit} ms"));
    }
    if let (Some(limit), Some(s)) = (args.max_gap_ms, &summary)
        && let Some(gap) = s.gap_ms_max
        && gap > limit
    {
        problems.push(format!(
            "the answers of a session stopped for {gap:.0} ms at a drop, over {limit} ms"
        ));
    }
    let finite = |v: f64| v.is_finite().then_some(v);
    let r = Report {
        sessions: all.len(),
        rate: args.rate,
        seconds: args.seconds,
        sent,
        answered,
        frames_per_s: answered as f64 / wall,
        latency_ms: [finite(p50), finite(p99), finite(max)],
        dropped: skipped,
        reordered,
        failed,
        broken_sessions: broken.len(),
        first_problem: broken.first().map(|s| s.as_str()),
        reconnects: summary,
        interruptions,
        problems,
    };
    if args.json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        print_text(&r, all.len() as f64 * args.rate);
    }
    if r.problems.is_empty() {
        Ok(())
    } else {
        Err(r.problems.join("; ").into())
    }
}

fn print_text(r: &Report, target: f64) {
    println!(
        "sessions {} x {} Hz for {} s",
        r.sessions, r.rate, r.seconds
    );
    println!(
        "frames sent {}, answered {}, {:.0} frames/s (target {target:.0})",
        r.sent, r.answered, r.frames_per_s
    );
    let ms = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3}"));
    println!(
        "latency ms: p50 {}, p99 {}, max {}",
        ms(r.latency_ms[0]),
        ms(r.latency_ms[1]),
        ms(r.latency_ms[2])
    );
    println!(
        "dropped {}, reordered {}, failed {}, broken sessions {}",
        r.dropped, r.reordered, r.failed, r.broken_sessions
    );
    if let Some(first) = r.first_problem {
        println!("first problem: {first}");
    }
    for i in &r.interruptions {
        println!("{}", i.describe());
    }
    if let Some(s) = &r.reconnects {
        println!("{}", s.describe());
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
