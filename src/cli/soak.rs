//! `handfit soak`: a long run against a server at a realistic mix of work, all at
//! once, to see that its memory, open files and database stay flat. Kept out of CI (it
//! runs for half an hour by default); docs/reliability.md has the commands.
//!
//! - Sessions: a pool of streaming sessions, each at a glove's rate for a random
//!   lifetime, then closed and a new one opened on a client's own calibration with
//!   that client's token.
//! - Calibrations: clients create calibrations from simulated fists, and erase their
//!   oldest user now and then (`DELETE /v1/users/{user}`).
//! - Principals: clients are created, their tokens rotated and the old ones revoked a
//!   little later, and whole clients deleted (their users erased) and replaced.
//!
//! A stream closed with 4001 after its token was revoked (or its client deleted), or
//! with 4004 after its calibration was erased, is an expected close; so is a stream or
//! request refused because it raced such a change. Everything else that goes wrong is
//! an error, counted by kind, and fails the run.
//!
//! Every `--sample` it reads the server's resident memory and open file descriptors
//! (`/proc/PID`, with `--pid`, on the server's machine), the SQLite database's size
//! (`--database`), and its own counters; at the end it judges whether the figures
//! stayed flat after the warm-up ([`verdict`]).
use super::CliError;
use crate::client::{self, Answer, ClientError, ClientStream, Endpoint};
use crate::estimation::Sensors;
use crate::sim::{CANDIDATE_2, SimPerson};
use crate::ws::protocol;
use futures_util::{SinkExt, StreamExt};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use reqwest::Method;
use serde::Serialize;
use serde_json::{Value, json};
use std::collections::{BTreeMap, HashSet, VecDeque};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::time::{Instant, MissedTickBehavior};
use tokio_tungstenite::tungstenite::Message;
use tokio_util::sync::CancellationToken;

#[derive(Debug, Clone, clap::Args)]
#[command(after_help = "\
--pid reads /proc/PID/status (VmRSS) and counts /proc/PID/fd, so it must run on the \
server's machine (as the server's user or root); without it the resident memory comes \
from the server's GET /metrics and open files are not sampled. --database is the SQLite \
file (its size plus its -wal file's); for PostgreSQL leave it out (the database size is \
not sampled). Exits non-zero on any error, or when the figures are judged not flat.")]
pub struct SoakArgs {
    /// The server, `http://HOST:PORT` or `ws://HOST:PORT`.
    #[arg(long, default_value = "http://127.0.0.1:8080")]
    pub url: String,
    /// The server's admin token (creates and deletes the clients).
    #[arg(long, env = "HANDFIT_ADMIN_TOKEN", hide_env_values = true)]
    pub admin_token: String,
    /// How long to run (e.g. `30m`, `10s`).
    #[arg(long, default_value = "30m")]
    pub duration: humantime::Duration,
    /// How often to sample the server and print a line.
    #[arg(long, default_value = "30s")]
    pub sample: humantime::Duration,
    /// The server process, to read its resident memory and open file descriptors from
    /// /proc (this machine only).
    #[arg(long)]
    pub pid: Option<u32>,
    /// The server's SQLite database file, to sample its size (with its -wal file).
    #[arg(long)]
    pub database: Option<PathBuf>,
    /// Streaming sessions open at once.
    #[arg(long, default_value_t = 50)]
    pub sessions: usize,
    /// The server's `--max-sessions`: a session refused (503) while fewer than this are
    /// open is an error; `--sessions` must stay below it.
    #[arg(long, default_value_t = crate::config::defaults::MAX_SESSIONS)]
    pub max_sessions: usize,
    /// Slowest frame rate of a session, per second (each draws its own).
    #[arg(long, default_value_t = 60.0)]
    pub rate_min: f64,
    /// Fastest frame rate of a session, per second.
    #[arg(long, default_value_t = 100.0)]
    pub rate_max: f64,
    /// Shortest lifetime of a session (each draws its own).
    #[arg(long, default_value = "10s")]
    pub lifetime_min: humantime::Duration,
    /// Longest lifetime of a session.
    #[arg(long, default_value = "60s")]
    pub lifetime_max: humantime::Duration,
    /// Clients alive at once, each with its own token and calibrations.
    #[arg(long, default_value_t = 8)]
    pub clients: usize,
    /// Calibrations a client holds; past them its oldest user is erased.
    #[arg(long, default_value_t = 3)]
    pub calibrations_per_client: usize,
    /// How often a calibration is created (by a client picked at random).
    #[arg(long, default_value = "2s")]
    pub calibration_every: humantime::Duration,
    /// How often a principal changes: a token rotated (its old one revoked a few
    /// seconds later), or every third time a client deleted and replaced.
    #[arg(long, default_value = "5s")]
    pub principal_every: humantime::Duration,
    /// Flatness: largest growth of resident memory, percent (see the verdict's rule).
    #[arg(long, default_value_t = 10.0)]
    pub max_rss_growth_pct: f64,
    /// Flatness: largest growth of open file descriptors.
    #[arg(long, default_value_t = 10.0)]
    pub max_fd_growth: f64,
    /// Flatness: largest growth of the database, percent.
    #[arg(long, default_value_t = 10.0)]
    pub max_db_growth_pct: f64,
    /// Seed of the random choices (lifetimes, rates, picks).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print the final report as one JSON object on standard output.
    #[arg(long)]
    pub json: bool,
}

/// After a session's last frame, answers still missing this long later are an error.
const DRAIN: Duration = Duration::from_secs(5);
/// A worker with no client ready to stream (all being replaced), or whose stream was
/// refused, tries again after this.
const NOTHING_READY: Duration = Duration::from_millis(100);
/// Error messages kept verbatim in the report, the first ones.
const EXAMPLES_KEPT: usize = 20;
/// Fewer samples than this are not judged for flatness (two per third at least).
const MIN_JUDGED_SAMPLES: usize = 6;
/// Hand sizes of the simulated users calibrated, cm.
const HAND_SIZES: [f64; 6] = [16.0, 17.0, 18.0, 19.0, 20.0, 21.0];

/// The run's counters, shared by every task.
#[derive(Debug, Default)]
struct Counters {
    requests: AtomicU64,
    frames_sent: AtomicU64,
    frames_answered: AtomicU64,
    sessions_opened: AtomicU64,
    sessions_closed: AtomicU64,
    sessions_open: AtomicU64,
    /// Closed by the server with 4001 after their token was revoked or client deleted.
    closed_by_revocation: AtomicU64,
    /// Closed by the server with 4004 after their calibration was erased.
    closed_by_erasure: AtomicU64,
    /// Streams and requests refused because they raced a revocation or an erasure.
    raced: AtomicU64,
    calibrations_created: AtomicU64,
    erasures: AtomicU64,
    calibrations_erased: AtomicU64,
    clients_created: AtomicU64,
    clients_deleted: AtomicU64,
    rotations: AtomicU64,
    revocations: AtomicU64,
    refused_below_limit: AtomicU64,
    errors: AtomicU64,
}

/// The counters at one moment, as reported.
#[derive(Debug, Clone, Serialize)]
pub struct Totals {
    pub requests: u64,
    pub frames_sent: u64,
    pub frames_answered: u64,
    pub sessions_opened: u64,
    pub sessions_closed: u64,
    pub closed_by_revocation: u64,
    pub closed_by_erasure: u64,
    pub raced: u64,
    pub calibrations_created: u64,
    pub erasures: u64,
    pub calibrations_erased: u64,
    pub clients_created: u64,
    pub clients_deleted: u64,
    pub rotations: u64,
    pub revocations: u64,
    pub refused_below_limit: u64,
    pub errors: u64,
}

impl Counters {
    fn totals(&self) -> Totals {
        let g = |a: &AtomicU64| a.load(Ordering::Relaxed);
        Totals {
            requests: g(&self.requests),
            frames_sent: g(&self.frames_sent),
            frames_answered: g(&self.frames_answered),
            sessions_opened: g(&self.sessions_opened),
            sessions_closed: g(&self.sessions_closed),
            closed_by_revocation: g(&self.closed_by_revocation),
            closed_by_erasure: g(&self.closed_by_erasure),
            raced: g(&self.raced),
            calibrations_created: g(&self.calibrations_created),
            erasures: g(&self.erasures),
            calibrations_erased: g(&self.calibrations_erased),
            clients_created: g(&self.clients_created),
            clients_deleted: g(&self.clients_deleted),
            rotations: g(&self.rotations),
            revocations: g(&self.revocations),
            refused_below_limit: g(&self.refused_below_limit),
            errors: g(&self.errors),
        }
    }
}

fn bump(a: &AtomicU64) {
    a.fetch_add(1, Ordering::Relaxed);
}

/// A client of the run: its current token and its calibrations, oldest first.
#[derive(Debug, Clone)]
struct Tenant {
    client_id: String,
    token_id: String,
    token: String,
    calibrations: VecDeque<(String, String)>,
}

/// What a session streams with.
struct Pick {
    client_id: String,
    token_id: String,
    token: String,
    calibration: String,
}

/// What every task shares.
struct Shared {
    args: SoakArgs,
    admin: Endpoint,
    http: reqwest::Client,
    /// Normalized fists, one per hand size.
    fists: Vec<Vec<Sensors>>,
    /// Frames of the four representative motions, cycled by every session.
    frames: Vec<[f64; 5]>,
    /// The clients of the run; `None` while one is being replaced.
    tenants: Vec<Mutex<Option<Tenant>>>,
    /// Token ids revoked, marked before the request (a stream may close before it
    /// answers).
    revoked_tokens: Mutex<HashSet<String>>,
    /// Clients deleted, marked before the request.
    deleted_clients: Mutex<HashSet<String>>,
    /// Calibrations erased, marked before the request.
    erased: Mutex<HashSet<String>>,
    counters: Counters,
    errors: Mutex<BTreeMap<String, u64>>,
    examples: Mutex<Vec<String>>,
    stop: CancellationToken,
}

impl Shared {
    fn error(&self, kind: impl Into<String>, message: impl std::fmt::Display) {
        bump(&self.counters.errors);
        *self.errors.lock().unwrap().entry(kind.into()).or_default() += 1;
        let mut ex = self.examples.lock().unwrap();
        if ex.len() < EXAMPLES_KEPT {
            ex.push(message.to_string());
        }
    }

    fn endpoint(&self, token: &str) -> Endpoint {
        Endpoint {
            token: Some(token.to_string()),
            ..self.admin.clone()
        }
    }

    /// A request; counted, and its failure recorded by kind (`route` names it without
    /// ids) unless `raced` says it lost a race with a revocation or erasure.
    async fn call(
        &self,
        endpoint: &Endpoint,
        method: Method,
        path: &str,
        route: &str,
        body: Option<&Value>,
        raced: impl Fn(&ClientError) -> bool,
    ) -> Option<Value> {
        bump(&self.counters.requests);
        let what = format!("{method} {path}");
        match endpoint
            .send_json(&self.http, method.clone(), path, body, &what)
            .await
        {
            Ok(v) => Some(v),
            Err(e) if raced(&e) => {
                bump(&self.counters.raced);
                None
            }
            Err(e) => {
                let kind = match e.status() {
                    Some(s) => format!("http {s} {method} {route}"),
                    None => format!("http failed {method} {route}"),
                };
                self.error(kind, crate::error_chain::chain(&e));
                None
            }
        }
    }

    fn token_gone(&self, token_id: &str, client_id: &str) -> bool {
        self.revoked_tokens.lock().unwrap().contains(token_id)
            || self.deleted_clients.lock().unwrap().contains(client_id)
    }

    /// A random client ready to stream, and one of its calibrations.
    fn pick(&self, rng: &mut StdRng) -> Option<Pick> {
        let n = self.tenants.len();
        let first = rng.random_range(0..n);
        (0..n).find_map(|k| {
            let slot = self.tenants[(first + k) % n].lock().unwrap();
            let t = slot.as_ref()?;
            if t.calibrations.is_empty() {
                return None;
            }
            let (calibration, _) = &t.calibrations[rng.random_range(0..t.calibrations.len())];
            Some(Pick {
                client_id: t.client_id.clone(),
                token_id: t.token_id.clone(),
                token: t.token.clone(),
                calibration: calibration.clone(),
            })
        })
    }

    /// `POST /v1/clients` with a name new to the run: the tenant, without calibrations.
    async fn create_client(&self) -> Option<Tenant> {
        let name = format!("soak-{}", &uuid::Uuid::new_v4().simple().to_string()[..12]);
        let v = self
            .call(
                &self.admin,
                Method::POST,
                "/v1/clients",
                "/v1/clients",
                Some(&json!({ "name": name })),
                |_| false,
            )
            .await?;
        let (Some(client_id), Some(token_id), Some(token)) = (
            v["client"]["id"].as_str(),
            v["token"]["id"].as_str(),
            v["token"]["token"].as_str(),
        ) else {
            self.error("unexpected answer POST /v1/clients", v);
            return None;
        };
        bump(&self.counters.clients_created);
        Some(Tenant {
            client_id: client_id.into(),
            token_id: token_id.into(),
            token: token.into(),
            calibrations: VecDeque::new(),
        })
    }

    /// `POST /v1/calibrations` as the tenant for a new user: its id and user.
    async fn create_calibration(
        &self,
        token: &str,
        token_id: &str,
        client_id: &str,
        rng: &mut StdRng,
    ) -> Option<(String, String)> {
        let user = format!(
            "soak-user-{}",
            &uuid::Uuid::new_v4().simple().to_string()[..12]
        );
        let fist = &self.fists[rng.random_range(0..self.fists.len())];
        let body = client::calibration_body(&user, fist, client::SimulatedMode::Personalized);
        let v = self
            .call(
                &self.endpoint(token),
                Method::POST,
                "/v1/calibrations",
                "/v1/calibrations",
                Some(&body),
                |e| auth_refused(e) && self.token_gone(token_id, client_id),
            )
            .await?;
        let Some(id) = v["id"].as_str() else {
            self.error("unexpected answer POST /v1/calibrations", v);
            return None;
        };
        bump(&self.counters.calibrations_created);
        Some((id.to_string(), user))
    }

    /// `DELETE /v1/users/{user}` with this endpoint; the calibrations are marked
    /// erased first. A client's token that was revoked meanwhile is refused: then the
    /// admin erases the user, so that nothing the run created stays behind.
    async fn erase_user(&self, endpoint: &Endpoint, who: Option<(&str, &str)>, user: &str) {
        let path = format!("/v1/users/{user}");
        let route = "/v1/users/{user}";
        let raced = |e: &ClientError| {
            auth_refused(e)
                && who.is_some_and(|(token_id, client)| self.token_gone(token_id, client))
        };
        let mut answer = self
            .call(endpoint, Method::DELETE, &path, route, None, raced)
            .await;
        if answer.is_none() && who.is_some() {
            answer = self
                .call(&self.admin, Method::DELETE, &path, route, None, |_| false)
                .await;
        }
        if let Some(v) = answer {
            bump(&self.counters.erasures);
            let n = v["calibrations"].as_array().map_or(0, |a| a.len());
            self.counters
                .calibrations_erased
                .fetch_add(n as u64, Ordering::Relaxed);
        }
    }
}

/// 401 or 403: what a revoked token gets.
fn auth_refused(e: &ClientError) -> bool {
    matches!(e.status(), Some(401 | 403))
}

/// One sample of the server and the run.
#[derive(Debug, Clone, Serialize)]
pub struct Sample {
    /// Seconds since the start.
    pub t_s: f64,
    /// The server's resident memory, bytes: /proc/PID/status VmRSS with `--pid`, else
    /// `process_resident_memory_bytes` from /metrics.
    pub rss_bytes: Option<u64>,
    /// Open file descriptors of the server (`--pid`).
    pub fds: Option<u64>,
    /// The SQLite file and its -wal file, bytes (`--database`).
    pub db_bytes: Option<u64>,
    /// `handfit_sessions_open` from the server's /metrics.
    pub server_sessions_open: Option<u64>,
    /// Sessions this run had open.
    pub sessions_open: u64,
    pub totals: Totals,
}

/// Whether the figures stayed flat after the warm-up; the rule is in [`verdict`].
#[derive(Debug, Clone, Serialize)]
pub struct Verdict {
    pub rule: &'static str,
    /// False with fewer than `MIN_JUDGED_SAMPLES` samples: then `flat` is `null`.
    pub judged: bool,
    pub flat: Option<bool>,
    /// Medians of the second and of the last third of the samples.
    pub rss_bytes: [Option<f64>; 2],
    pub rss_growth_pct: Option<f64>,
    pub fds: [Option<f64>; 2],
    pub fd_growth: Option<f64>,
    pub db_bytes: [Option<f64>; 2],
    pub db_growth_bytes: Option<f64>,
    pub db_growth_pct: Option<f64>,
    /// What was over its limit.
    pub reasons: Vec<String>,
}

/// The final report (`--json`).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub url: String,
    pub duration_s: f64,
    /// How long it really ran, seconds (the end of the last session included).
    pub ran_s: f64,
    pub sample_s: f64,
    pub sessions: usize,
    pub clients: usize,
    pub samples: Vec<Sample>,
    pub totals: Totals,
    /// Errors by kind; empty in a good run.
    pub errors: BTreeMap<String, u64>,
    /// The first error messages, verbatim.
    pub error_examples: Vec<String>,
    pub verdict: Verdict,
}

const RULE: &str = "samples split in thirds by order; the first third is warm-up; flat when, \
from the median of the second third to the median of the last third, resident memory grows \
by at most --max-rss-growth-pct percent, open fds by at most --max-fd-growth and the database \
by at most --max-db-growth-pct percent (each where sampled); fewer than 6 samples are not judged";

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    })
}

/// The flatness verdict. Decision (the task leaves the rule open; this is it, as
/// `RULE` says in the report): the first third of the samples is the warm-up (pools
/// filling, caches, the database reaching its retention); the median of the second
/// third is the baseline and the median of the last third the end, medians so that the
/// moment a sample falls in the sessions' churn does not count. Growth is end minus
/// baseline: percent of the baseline for memory and database, a count for fds.
pub fn verdict(samples: &[Sample], args: &SoakArgs) -> Verdict {
    let n = samples.len();
    let judged = n >= MIN_JUDGED_SAMPLES;
    let (mid, last) = if judged {
        (&samples[n / 3..2 * n / 3], &samples[2 * n / 3..])
    } else {
        (&samples[..0], &samples[..0])
    };
    let med = |s: &[Sample], f: fn(&Sample) -> Option<u64>| {
        median(s.iter().filter_map(f).map(|v| v as f64).collect())
    };
    let rss = [med(mid, |s| s.rss_bytes), med(last, |s| s.rss_bytes)];
    let fds = [med(mid, |s| s.fds), med(last, |s| s.fds)];
    let db = [med(mid, |s| s.db_bytes), med(last, |s| s.db_bytes)];
    let pct = |[a, b]: [Option<f64>; 2]| match (a, b) {
        (Some(a), Some(b)) if a > 0.0 => Some((b - a) / a * 100.0),
        _ => None,
    };
    let delta = |[a, b]: [Option<f64>; 2]| Some(b? - a?);
    let rss_growth_pct = pct(rss);
    let fd_growth = delta(fds);
    let db_growth_pct = pct(db);
    let mut reasons = Vec::new();
    if let Some(g) = rss_growth_pct
        && g > args.max_rss_growth_pct
    {
        reasons.push(format!(
            "resident memory grew {g:.1}% (limit {}%)",
            args.max_rss_growth_pct
        ));
    }
    if let Some(g) = fd_growth
        && g > args.max_fd_growth
    {
        reasons.push(format!(
            "open fds grew by {g:.0} (limit {})",
            args.max_fd_growth
        ));
    }
    if let Some(g) = db_growth_pct
        && g > args.max_db_growth_pct
    {
        reasons.push(format!(
            "the database grew {g:.1}% (limit {}%)",
            args.max_db_growth_pct
        ));
    }
    Verdict {
        rule: RULE,
        judged,
        flat: judged.then_some(reasons.is_empty()),
        rss_bytes: rss,
        rss_growth_pct,
        fds,
        fd_growth,
        db_bytes: db,
        db_growth_bytes: delta(db),
        db_growth_pct,
        reasons,
    }
}

pub async fn run(args: SoakArgs) -> Result<(), CliError> {
    let json = args.json;
    let report = soak(args).await?;
    if json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print_text(&report);
    }
    let mut problems = Vec::new();
    if report.totals.errors > 0 {
        problems.push(format!("{} errors", report.totals.errors));
    }
    if report.verdict.flat == Some(false) {
        problems.push(format!("not flat: {}", report.verdict.reasons.join(", ")));
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems.join("; ").into())
    }
}

fn check(args: &SoakArgs) -> Result<(), CliError> {
    let d = |d: humantime::Duration| Duration::from(d);
    if args.sessions == 0 || args.clients == 0 || args.calibrations_per_client == 0 {
        return Err("--sessions, --clients and --calibrations-per-client must be positive".into());
    }
    if args.sessions >= args.max_sessions {
        return Err("--sessions must stay below --max-sessions (the server's)".into());
    }
    if !(args.rate_min > 0.0 && args.rate_min <= args.rate_max && args.rate_max.is_finite()) {
        return Err("give 0 < --rate-min <= --rate-max".into());
    }
    if d(args.lifetime_min).is_zero() || args.lifetime_min > args.lifetime_max {
        return Err("give 0 < --lifetime-min <= --lifetime-max".into());
    }
    for (flag, v) in [
        ("--duration", args.duration),
        ("--sample", args.sample),
        ("--calibration-every", args.calibration_every),
        ("--principal-every", args.principal_every),
    ] {
        if d(v).is_zero() {
            return Err(format!("{flag} must be positive").into());
        }
    }
    Ok(())
}

/// The run: sets up the clients, runs every task until `--duration` is up, closes the
/// sessions, deletes what it created, and reports.
pub async fn soak(args: SoakArgs) -> Result<Report, CliError> {
    check(&args)?;
    let admin = Endpoint::parse(&args.url, Some(args.admin_token.clone()))?;
    let http = reqwest::Client::builder()
        .timeout(Duration::from_secs(30))
        .build()?;
    let fists = HAND_SIZES
        .iter()
        .enumerate()
        .map(|(k, h)| {
            SimPerson::new(*h, 10 + k as u64)
                .fist(20, 1)
                .into_iter()
                .map(|f| f.s)
                .collect()
        })
        .collect();
    let person = SimPerson::new(19.0, 1);
    let mut frames: Vec<[f64; 5]> = Vec::new();
    for (k, m) in CANDIDATE_2.iter().enumerate() {
        frames.extend(
            person
                .trial(m, 100 + k as u64)
                .iter()
                .map(|f| <[f64; 5]>::from(f.s)),
        );
    }
    let sh = Arc::new(Shared {
        tenants: (0..args.clients).map(|_| Mutex::new(None)).collect(),
        args,
        admin,
        http,
        fists,
        frames,
        revoked_tokens: Mutex::default(),
        deleted_clients: Mutex::default(),
        erased: Mutex::default(),
        counters: Counters::default(),
        errors: Mutex::default(),
        examples: Mutex::default(),
        stop: CancellationToken::new(),
    });
    let mut rng = StdRng::seed_from_u64(sh.args.seed);
    for slot in 0..sh.args.clients {
        fill(&sh, slot, &mut rng).await;
    }
    if sh.pick(&mut rng).is_none() {
        return Err(format!(
            "no client could be set up with a calibration: {}",
            sh.examples.lock().unwrap().join("; ")
        )
        .into());
    }

    let origin = Instant::now();
    let duration = Duration::from(sh.args.duration);
    let mut tasks = tokio::task::JoinSet::new();
    for i in 0..sh.args.sessions {
        let rng = StdRng::seed_from_u64(sh.args.seed.wrapping_add(1000 + i as u64));
        tasks.spawn(session_worker(sh.clone(), rng));
    }
    tasks.spawn(calibration_churn(sh.clone(), rng.clone()));
    tasks.spawn(principal_churn(
        sh.clone(),
        StdRng::seed_from_u64(sh.args.seed.wrapping_add(7)),
    ));
    let sampler = tokio::spawn(sampler(sh.clone(), origin));
    tokio::time::sleep(duration).await;
    sh.stop.cancel();
    while let Some(r) = tasks.join_next().await {
        r?;
    }
    let samples = sampler.await?;
    clean_up(&sh).await;
    let ran_s = origin.elapsed().as_secs_f64();
    let verdict = verdict(&samples, &sh.args);
    Ok(Report {
        url: sh.args.url.clone(),
        duration_s: duration.as_secs_f64(),
        ran_s,
        sample_s: Duration::from(sh.args.sample).as_secs_f64(),
        sessions: sh.args.sessions,
        clients: sh.args.clients,
        samples,
        totals: sh.counters.totals(),
        errors: sh.errors.lock().unwrap().clone(),
        error_examples: sh.examples.lock().unwrap().clone(),
        verdict,
    })
}

/// A new client in `slot`, with its first calibration.
async fn fill(sh: &Shared, slot: usize, rng: &mut StdRng) {
    let Some(mut t) = sh.create_client().await else {
        return;
    };
    if let Some(c) = sh
        .create_calibration(&t.token, &t.token_id, &t.client_id, rng)
        .await
    {
        t.calibrations.push_back(c);
    }
    *sh.tenants[slot].lock().unwrap() = Some(t);
}

/// One place in the pool of sessions: a session after another until the end.
async fn session_worker(sh: Arc<Shared>, mut rng: StdRng) {
    // Spread the first openings over a second.
    tokio::time::sleep(Duration::from_millis(rng.random_range(0..1000))).await;
    while !sh.stop.is_cancelled() {
        let Some(pick) = sh.pick(&mut rng) else {
            tokio::time::sleep(NOTHING_READY).await;
            continue;
        };
        let lifetime = Duration::from_secs_f64(rng.random_range(
            Duration::from(sh.args.lifetime_min).as_secs_f64()
                ..=Duration::from(sh.args.lifetime_max).as_secs_f64(),
        ));
        let rate = rng.random_range(sh.args.rate_min..=sh.args.rate_max);
        let offset = rng.random_range(0..sh.frames.len());
        if !session(&sh, &pick, lifetime, rate, offset).await {
            // Not opened: do not spin on a server that refuses.
            tokio::time::sleep(NOTHING_READY).await;
        }
    }
}

/// How a session ended.
enum End {
    /// It ran its lifetime (or the run ended) and every frame was answered.
    Done,
    /// The server closed it with this frame.
    Closed(Option<tokio_tungstenite::tungstenite::protocol::CloseFrame>),
    /// Something else broke it: the error's kind and message.
    Broken(&'static str, String),
}

/// One session: opens, streams at `rate` for `lifetime`, closes; counts what happened.
/// False when it did not open.
async fn session(sh: &Shared, pick: &Pick, lifetime: Duration, rate: f64, offset: usize) -> bool {
    let c = &sh.counters;
    let endpoint = sh.endpoint(&pick.token);
    let mut ws = match endpoint.connect(&pick.calibration).await {
        Ok(ws) => ws,
        Err(e) => {
            refused(sh, pick, e);
            return false;
        }
    };
    bump(&c.sessions_opened);
    c.sessions_open.fetch_add(1, Ordering::Relaxed);
    let end = stream(sh, &mut ws, lifetime, rate, offset).await;
    c.sessions_open.fetch_sub(1, Ordering::Relaxed);
    match end {
        End::Done => {
            let _ = tokio::time::timeout(
                Duration::from_secs(2),
                ws.close(Some(client::normal_close())),
            )
            .await;
            bump(&c.sessions_closed);
        }
        End::Closed(frame) => {
            let code = frame.as_ref().map(|f| u16::from(f.code));
            let expected = match code {
                Some(4001) if sh.token_gone(&pick.token_id, &pick.client_id) => {
                    Some(&c.closed_by_revocation)
                }
                Some(4004) if sh.erased.lock().unwrap().contains(&pick.calibration) => {
                    Some(&c.closed_by_erasure)
                }
                _ => None,
            };
            match expected {
                Some(counter) => {
                    bump(counter);
                    bump(&c.sessions_closed);
                }
                None => sh.error(
                    format!(
                        "close {}",
                        code.map_or("without code".into(), |c| c.to_string())
                    ),
                    client::close_text(&frame),
                ),
            }
        }
        End::Broken(kind, message) => sh.error(kind, message),
    }
    true
}

/// A stream that was not opened: raced a revocation or erasure, or an error.
fn refused(sh: &Shared, pick: &Pick, e: ClientError) {
    let c = &sh.counters;
    let raced = match e.status() {
        Some(401 | 403) => sh.token_gone(&pick.token_id, &pick.client_id),
        Some(404) => sh.erased.lock().unwrap().contains(&pick.calibration),
        _ => false,
    };
    if raced {
        bump(&c.raced);
        return;
    }
    let kind = match e.status() {
        Some(503) if (c.sessions_open.load(Ordering::Relaxed) as usize) < sh.args.max_sessions => {
            bump(&c.refused_below_limit);
            "stream refused 503 below --max-sessions".to_string()
        }
        Some(s) => format!("stream refused {s}"),
        None => "stream connect failed".to_string(),
    };
    sh.error(kind, crate::error_chain::chain(&e));
}

/// The frames of one session and their answers, in order.
async fn stream(
    sh: &Shared,
    ws: &mut ClientStream,
    lifetime: Duration,
    rate: f64,
    offset: usize,
) -> End {
    let c = &sh.counters;
    let start = Instant::now();
    let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / rate));
    tick.set_missed_tick_behavior(MissedTickBehavior::Burst);
    let until = tokio::time::sleep_until(start + lifetime);
    tokio::pin!(until);
    let drain = tokio::time::sleep(Duration::from_secs(3600));
    tokio::pin!(drain);
    let (mut sent, mut expected) = (0u64, 0u64);
    let mut sending = true;
    let mut buf = Vec::with_capacity(128);
    loop {
        tokio::select! {
            _ = tick.tick(), if sending => {
                let s = sh.frames[(offset + sent as usize) % sh.frames.len()];
                protocol::write_client_frame(&mut buf, sent, &s.into(), None, None);
                let text = String::from_utf8(std::mem::take(&mut buf)).expect("serde_json writes UTF-8");
                sent += 1;
                bump(&c.frames_sent);
                if let Err(e) = ws.send(Message::text(text)).await {
                    return End::Broken("stream send failed", e.to_string());
                }
            }
            _ = &mut until, if sending => {
                sending = false;
                drain.as_mut().reset(Instant::now() + DRAIN);
                if expected >= sent { return End::Done; }
            }
            _ = sh.stop.cancelled(), if sending => {
                sending = false;
                drain.as_mut().reset(Instant::now() + DRAIN);
                if expected >= sent { return End::Done; }
            }
            _ = &mut drain, if !sending => {
                return End::Broken(
                    "answers missing",
                    format!("{} of {sent} answers missing {} s after the last frame", sent - expected, DRAIN.as_secs()),
                );
            }
            m = ws.next() => match m {
                Some(Ok(Message::Text(text))) => {
                    match serde_json::from_str::<Answer>(text.as_str()) {
                        Ok(a) if a.kind.is_none() && a.seq == Some(expected) => {
                            expected += 1;
                            bump(&c.frames_answered);
                        }
                        Ok(a) if a.kind.is_none() => {
                            return End::Broken("answer out of order", format!("answer {:?}, expected {expected}", a.seq));
                        }
                        Ok(a) => {
                            return End::Broken("error frame", format!("error frame {}: {}", a.kind.unwrap_or_default(), a.detail.unwrap_or_default()));
                        }
                        Err(e) => return End::Broken("unreadable answer", e.to_string()),
                    }
                    if !sending && expected >= sent {
                        return End::Done;
                    }
                }
                Some(Ok(Message::Close(f))) => return End::Closed(f),
                Some(Ok(_)) => {}
                Some(Err(e)) => return End::Broken("stream read failed", e.to_string()),
                None => return End::Broken("stream ended without close", "the connection ended".into()),
            },
        }
    }
}

/// Creates a calibration every `--calibration-every` for a random client; a client
/// past `--calibrations-per-client` erases its oldest user.
async fn calibration_churn(sh: Arc<Shared>, mut rng: StdRng) {
    let mut every = tokio::time::interval(sh.args.calibration_every.into());
    every.tick().await;
    loop {
        tokio::select! {
            _ = every.tick() => {}
            _ = sh.stop.cancelled() => return,
        }
        let slot = rng.random_range(0..sh.tenants.len());
        let Some(t) = sh.tenants[slot].lock().unwrap().clone() else {
            continue;
        };
        let Some(created) = sh
            .create_calibration(&t.token, &t.token_id, &t.client_id, &mut rng)
            .await
        else {
            continue;
        };
        // The client may have been deleted meanwhile: then its new user goes too.
        let oldest = {
            let mut guard = sh.tenants[slot].lock().unwrap();
            match guard.as_mut() {
                Some(now) if now.client_id == t.client_id => {
                    now.calibrations.push_back(created);
                    if now.calibrations.len() > sh.args.calibrations_per_client {
                        now.calibrations.pop_front().map(|c| (c, false))
                    } else {
                        None
                    }
                }
                _ => Some((created, true)),
            }
        };
        if let Some(((id, user), orphan)) = oldest {
            sh.erased.lock().unwrap().insert(id);
            if orphan {
                sh.erase_user(&sh.admin, None, &user).await;
            } else {
                sh.erase_user(
                    &sh.endpoint(&t.token),
                    Some((&t.token_id, &t.client_id)),
                    &user,
                )
                .await;
            }
        }
    }
}

/// Every `--principal-every`, the first time at once: a token rotated (the old one
/// revoked a little later, within `--lifetime-min`, so that streams opened with it are
/// still open), or every third time a client deleted with its users and replaced.
async fn principal_churn(sh: Arc<Shared>, mut rng: StdRng) {
    let mut every = tokio::time::interval(sh.args.principal_every.into());
    // Old tokens waiting for their revocation: (client, token).
    let pending: Arc<Mutex<Vec<(String, String)>>> = Arc::default();
    let mut revokes = tokio::task::JoinSet::new();
    for turn in 0u64.. {
        tokio::select! {
            _ = every.tick() => {}
            _ = sh.stop.cancelled() => break,
        }
        let slot = rng.random_range(0..sh.tenants.len());
        if turn % 3 == 2 {
            replace(&sh, slot, &mut rng).await;
            continue;
        }
        let Some(t) = sh.tenants[slot].lock().unwrap().clone() else {
            continue;
        };
        let path = format!("/v1/clients/{}/tokens", t.client_id);
        let gone = |e: &ClientError| {
            e.status() == Some(404) && sh.deleted_clients.lock().unwrap().contains(&t.client_id)
        };
        let Some(v) = sh
            .call(
                &sh.admin,
                Method::POST,
                &path,
                "/v1/clients/{id}/tokens",
                None,
                gone,
            )
            .await
        else {
            continue;
        };
        let (Some(id), Some(token)) = (v["id"].as_str(), v["token"].as_str()) else {
            sh.error("unexpected answer POST /v1/clients/{id}/tokens", v);
            continue;
        };
        bump(&sh.counters.rotations);
        if let Some(now) = sh.tenants[slot].lock().unwrap().as_mut()
            && now.client_id == t.client_id
        {
            now.token_id = id.to_string();
            now.token = token.to_string();
        }
        let old = (t.client_id, t.token_id);
        pending.lock().unwrap().push(old.clone());
        let delay = Duration::from_secs_f64(
            rng.random_range(0.0..=Duration::from(sh.args.lifetime_min).as_secs_f64()),
        );
        let (sh, pending) = (sh.clone(), pending.clone());
        revokes.spawn(async move {
            tokio::time::sleep(delay).await;
            let mine = {
                let mut p = pending.lock().unwrap();
                p.iter().position(|x| *x == old).map(|i| p.swap_remove(i))
            };
            if let Some((client, token)) = mine {
                revoke(&sh, &client, &token).await;
            }
        });
    }
    // The revocations still waiting are made now: every rotated token is revoked.
    revokes.abort_all();
    while revokes.join_next().await.is_some() {}
    let left = std::mem::take(&mut *pending.lock().unwrap());
    for (client, token) in left {
        revoke(&sh, &client, &token).await;
    }
}

/// `DELETE /v1/clients/{id}/tokens/{token_id}`, marked first.
async fn revoke(sh: &Shared, client_id: &str, token_id: &str) {
    if sh.deleted_clients.lock().unwrap().contains(client_id) {
        return;
    }
    sh.revoked_tokens
        .lock()
        .unwrap()
        .insert(token_id.to_string());
    let path = format!("/v1/clients/{client_id}/tokens/{token_id}");
    let gone = |e: &ClientError| {
        e.status() == Some(404) && sh.deleted_clients.lock().unwrap().contains(client_id)
    };
    if sh
        .call(
            &sh.admin,
            Method::DELETE,
            &path,
            "/v1/clients/{id}/tokens/{token_id}",
            None,
            gone,
        )
        .await
        .is_some()
    {
        bump(&sh.counters.revocations);
    }
}

/// Deletes the client in `slot` (its streams close with 4001), erases its users, and
/// puts a new client there.
async fn replace(sh: &Shared, slot: usize, rng: &mut StdRng) {
    let Some(t) = sh.tenants[slot].lock().unwrap().take() else {
        return;
    };
    retire(sh, &t).await;
    fill(sh, slot, rng).await;
}

/// Deletes a client and erases its users, marked first.
async fn retire(sh: &Shared, t: &Tenant) {
    sh.deleted_clients
        .lock()
        .unwrap()
        .insert(t.client_id.clone());
    sh.erased
        .lock()
        .unwrap()
        .extend(t.calibrations.iter().map(|(id, _)| id.clone()));
    let path = format!("/v1/clients/{}", t.client_id);
    if sh
        .call(
            &sh.admin,
            Method::DELETE,
            &path,
            "/v1/clients/{id}",
            None,
            |_| false,
        )
        .await
        .is_some()
    {
        bump(&sh.counters.clients_deleted);
    }
    for (_, user) in &t.calibrations {
        sh.erase_user(&sh.admin, None, user).await;
    }
}

/// At the end: every client of the run deleted and its users erased.
async fn clean_up(sh: &Shared) {
    for slot in &sh.tenants {
        let t = slot.lock().unwrap().take();
        if let Some(t) = t {
            retire(sh, &t).await;
        }
    }
}

/// Samples every `--sample` until the end, printing a line for each (on standard
/// error, so that `--json`'s standard output is the report alone).
async fn sampler(sh: Arc<Shared>, origin: Instant) -> Vec<Sample> {
    let period = Duration::from(sh.args.sample);
    let mut every = tokio::time::interval_at(origin + period, period);
    every.set_missed_tick_behavior(MissedTickBehavior::Delay);
    let mut samples = Vec::new();
    loop {
        tokio::select! {
            _ = every.tick() => {}
            _ = sh.stop.cancelled() => return samples,
        }
        let s = sample(&sh, origin).await;
        eprintln!("{}", sample_line(&s));
        samples.push(s);
    }
}

async fn sample(sh: &Shared, origin: Instant) -> Sample {
    let t_s = origin.elapsed().as_secs_f64();
    bump(&sh.counters.requests);
    let metrics = match sh.admin.server_memory(&sh.http).await {
        Ok(m) => Some(m),
        Err(e) => {
            sh.error("metrics unreadable", crate::error_chain::chain(&e));
            None
        }
    };
    let mut rss_bytes = metrics.map(|(rss, _)| rss as u64);
    let mut fds = None;
    if let Some(pid) = sh.args.pid {
        match proc_figures(pid) {
            Ok((rss, n)) => {
                rss_bytes = Some(rss);
                fds = Some(n);
            }
            Err(e) => sh.error("server process unreadable", format!("/proc/{pid}: {e}")),
        }
    }
    let db_bytes = match &sh.args.database {
        Some(path) => match database_size(path) {
            Ok(n) => Some(n),
            Err(e) => {
                sh.error("database unreadable", format!("{}: {e}", path.display()));
                None
            }
        },
        None => None,
    };
    Sample {
        t_s,
        rss_bytes,
        fds,
        db_bytes,
        server_sessions_open: metrics.and_then(|(_, open)| open).map(|v| v as u64),
        sessions_open: sh.counters.sessions_open.load(Ordering::Relaxed),
        totals: sh.counters.totals(),
    }
}

/// VmRSS (bytes) from /proc/PID/status and the entries of /proc/PID/fd.
fn proc_figures(pid: u32) -> std::io::Result<(u64, u64)> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status"))?;
    let rss_kb = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        .ok_or_else(|| std::io::Error::other("no VmRSS line"))?;
    let fds = std::fs::read_dir(format!("/proc/{pid}/fd"))?.count() as u64;
    Ok((rss_kb * 1024, fds))
}

/// The SQLite file and its -wal file (absent: 0), bytes.
fn database_size(path: &std::path::Path) -> std::io::Result<u64> {
    let main = std::fs::metadata(path)?.len();
    let mut wal = path.as_os_str().to_owned();
    wal.push("-wal");
    let wal = match std::fs::metadata(PathBuf::from(wal)) {
        Ok(m) => m.len(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => 0,
        Err(e) => return Err(e),
    };
    Ok(main + wal)
}

fn mib(v: Option<u64>) -> String {
    v.map_or("-".into(), |v| format!("{:.1}", v as f64 / 1048576.0))
}

fn opt(v: Option<u64>) -> String {
    v.map_or("-".into(), |v| v.to_string())
}

fn sample_line(s: &Sample) -> String {
    let t = &s.totals;
    format!(
        "t {:>6.0} s  rss {} MiB  fds {}  db {} MiB  open {} (server {})  requests {}  frames {}  sessions {}/{}  revoked {} (closed {})  erased {} (closed {})  errors {}",
        s.t_s,
        mib(s.rss_bytes),
        opt(s.fds),
        mib(s.db_bytes),
        s.sessions_open,
        opt(s.server_sessions_open),
        t.requests,
        t.frames_answered,
        t.sessions_opened,
        t.sessions_closed,
        t.revocations,
        t.closed_by_revocation,
        t.erasures,
        t.closed_by_erasure,
        t.errors,
    )
}

fn print_text(r: &Report) {
    let t = &r.totals;
    println!(
        "soak of {} for {:.0} s ({} sessions, {} clients), {} samples",
        r.url,
        r.ran_s,
        r.sessions,
        r.clients,
        r.samples.len()
    );
    println!(
        "requests {}, frames sent {} answered {}, sessions opened {} closed {}",
        t.requests, t.frames_sent, t.frames_answered, t.sessions_opened, t.sessions_closed
    );
    println!(
        "clients created {} deleted {}, tokens rotated {} revoked {}, calibrations created {}, users erased {} ({} calibrations)",
        t.clients_created,
        t.clients_deleted,
        t.rotations,
        t.revocations,
        t.calibrations_created,
        t.erasures,
        t.calibrations_erased
    );
    println!(
        "expected closes: 4001 {}, 4004 {}; raced refusals {}",
        t.closed_by_revocation, t.closed_by_erasure, t.raced
    );
    println!(
        "errors {} (refused below --max-sessions {})",
        t.errors, t.refused_below_limit
    );
    for (kind, n) in &r.errors {
        println!("  {n} x {kind}");
    }
    for e in &r.error_examples {
        println!("  e.g. {e}");
    }
    let v = &r.verdict;
    let f = |v: Option<f64>, unit: f64| v.map_or("-".into(), |v| format!("{:.1}", v / unit));
    println!(
        "after warm-up (median of 2nd third -> last third): rss {} -> {} MiB ({} %), fds {} -> {}, db {} -> {} MiB ({} %)",
        f(v.rss_bytes[0], 1048576.0),
        f(v.rss_bytes[1], 1048576.0),
        f(v.rss_growth_pct, 1.0),
        f(v.fds[0], 1.0),
        f(v.fds[1], 1.0),
        f(v.db_bytes[0], 1048576.0),
        f(v.db_bytes[1], 1048576.0),
        f(v.db_growth_pct, 1.0),
    );
    match v.flat {
        Some(true) => println!("verdict: flat"),
        Some(false) => println!("verdict: NOT flat: {}", v.reasons.join(", ")),
        None => println!("verdict: not judged (fewer than {MIN_JUDGED_SAMPLES} samples)"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cmd {
        #[command(flatten)]
        args: SoakArgs,
    }

    fn args() -> SoakArgs {
        Cmd::parse_from(["soak", "--admin-token", "t"]).args
    }

    fn at(rss: u64, fds: u64, db: u64) -> Sample {
        Sample {
            t_s: 0.0,
            rss_bytes: Some(rss),
            fds: Some(fds),
            db_bytes: Some(db),
            server_sessions_open: None,
            sessions_open: 0,
            totals: Counters::default().totals(),
        }
    }

    #[test]
    fn warm_up_growth_does_not_count() {
        // The first third grows; the second and last thirds are alike.
        let mut s: Vec<Sample> = (0..3).map(|k| at(10 + 40 * k, 5 + k, 100 * k)).collect();
        s.extend((0..6).map(|k| at(100 + k % 2, 30 + k % 2, 1000)));
        let v = verdict(&s, &args());
        assert!(v.judged);
        assert_eq!(v.flat, Some(true), "{v:?}");
        assert_eq!(v.db_growth_bytes, Some(0.0));
    }

    #[test]
    fn growth_after_warm_up_is_not_flat() {
        let s: Vec<Sample> = (0..9).map(|k| at(100 + 20 * k, 30 + 5 * k, 1000)).collect();
        let v = verdict(&s, &args());
        assert_eq!(v.flat, Some(false));
        assert_eq!(v.reasons.len(), 2, "{:?}", v.reasons);
        // medians of [3,4,5] and [6,7,8]
        assert_eq!(v.rss_bytes, [Some(180.0), Some(240.0)]);
        assert_eq!(v.fd_growth, Some(15.0));
    }

    #[test]
    fn few_samples_are_not_judged() {
        let s: Vec<Sample> = (0..5).map(|k| at(100 * (k + 1), 1, 1)).collect();
        let v = verdict(&s, &args());
        assert!(!v.judged);
        assert_eq!(v.flat, None);
    }

    #[test]
    fn defaults_are_the_documented_ones() {
        let a = args();
        assert_eq!(Duration::from(a.duration), Duration::from_secs(1800));
        assert_eq!(Duration::from(a.sample), Duration::from_secs(30));
        assert!(check(&a).is_ok());
    }
}
