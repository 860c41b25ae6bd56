//! The store under faults, through the real binary: a disk that fills and is freed, a
//! write lock held by another process past the busy timeout, the database file
//! removed and put back, SIGKILL during concurrent writes (SQLite and PostgreSQL,
//! many times over), PostgreSQL killed and restarted, and PostgreSQL cut off from the
//! server. In each: writes that cannot succeed answer `503 unavailable` problem+json
//! with `Retry-After` within the store's deadline, `/readyz` follows, nothing
//! acknowledged is lost, session records are written once the database takes writes,
//! and the server recovers without a restart of its own. After the SIGKILL cycles the
//! audit log, read whole, has exactly one `ok` entry for each committed creation and
//! delete and none for anything that did not commit, writes the kill cut off included.
//!
//! The tests take turns (timings are asserted), and each is bounded in time.

use crate::common::pg;
use crate::common::{TestServer, expect_problem, formula_fist, formula_profile};
use futures_util::{SinkExt, StreamExt};
use serde_json::{Value, json};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::Message;

/// Longest a store operation takes (`handfit::store::OPERATION_DEADLINE`), with a
/// margin for the request around it.
fn deadline() -> Duration {
    handfit::store::OPERATION_DEADLINE + Duration::from_secs(1)
}

/// One test at a time, each within `limit`.
async fn bounded(limit: Duration, test: impl Future<Output = ()>) {
    static TURN: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());
    let _turn = TURN.lock().await;
    assert!(
        unsafe { libc::geteuid() } == 0,
        "the fault suite runs as root (it mounts file systems)"
    );
    tokio::time::timeout(limit, test)
        .await
        .unwrap_or_else(|_| panic!("the test did not finish within {limit:?}"));
}

/// A client whose requests end well after the server's deadline, so a hang shows.
fn client() -> reqwest::Client {
    reqwest::Client::builder()
        .timeout(Duration::from_secs(30))
        .build()
        .unwrap()
}

async fn add_profile(c: &reqwest::Client, s: &TestServer, name: &str, h: f64) -> reqwest::Response {
    c.post(s.http("/v1/base-persons"))
        .bearer_auth(&s.admin_token)
        .json(&json!({ "profile": formula_profile(name, h) }))
        .send()
        .await
        .unwrap()
}

async fn calibrate(c: &reqwest::Client, s: &TestServer, user: &str) -> reqwest::Response {
    c.post(s.http("/v1/calibrations"))
        .json(&json!({ "user": user, "fist": formula_fist(18.0) }))
        .send()
        .await
        .unwrap()
}

async fn id_of(resp: reqwest::Response) -> String {
    let status = resp.status();
    let body: Value = resp.json().await.unwrap();
    assert_eq!(status, 201, "{body}");
    body["id"].as_str().unwrap().to_string()
}

async fn ready(c: &reqwest::Client, s: &TestServer) -> u16 {
    c.get(s.http("/readyz"))
        .send()
        .await
        .map(|r| r.status().as_u16())
        .unwrap_or(0)
}

/// Polls `/readyz` until it answers `want`; how long that took.
async fn until_ready_is(
    c: &reqwest::Client,
    s: &TestServer,
    want: u16,
    within: Duration,
) -> Duration {
    let started = Instant::now();
    loop {
        if ready(c, s).await == want {
            return started.elapsed();
        }
        assert!(
            started.elapsed() < within,
            "/readyz did not answer {want} within {within:?}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Asserts a `503 unavailable` problem with a `Retry-After`; returns the header.
async fn expect_unavailable(resp: reqwest::Response) -> u32 {
    let retry: u32 = resp
        .headers()
        .get("retry-after")
        .expect("a Retry-After header")
        .to_str()
        .unwrap()
        .parse()
        .unwrap();
    expect_problem(resp, 503, "unavailable").await;
    assert!(retry >= 1);
    retry
}

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// Streams a few frames to `calibration` and closes normally: the session's record is
/// then the recorder's to write; it shows in `/v1/sessions`.
async fn stream_a_session(s: &TestServer, calibration: &str) {
    let ws = open_session(s, calibration).await;
    close_session(ws).await;
}

/// Opens a stream and has three frames answered.
async fn open_session(s: &TestServer, calibration: &str) -> Ws {
    let url = s.ws_url(&format!("/v1/calibrations/{calibration}/stream"));
    let (mut ws, _) = tokio_tungstenite::connect_async(url).await.unwrap();
    for seq in 0..3u64 {
        let frame = json!({ "seq": seq, "s": [60.0, 70.0, 80.0, 90.0, 100.0], "t": seq * 10 });
        ws.send(Message::text(frame.to_string())).await.unwrap();
        loop {
            match ws.next().await.unwrap().unwrap() {
                Message::Text(_) => break,
                Message::Ping(_) | Message::Pong(_) => continue,
                other => panic!("unexpected {other:?}"),
            }
        }
    }
    ws
}

async fn close_session(mut ws: Ws) {
    ws.close(None).await.unwrap();
    while let Some(Ok(_)) = ws.next().await {}
}

/// The number of finished sessions the server has recorded.
async fn recorded_sessions(c: &reqwest::Client, s: &TestServer) -> usize {
    let resp = c
        .get(s.http("/v1/sessions?limit=1000"))
        .bearer_auth(&s.admin_token)
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 200);
    let body: Value = resp.json().await.unwrap();
    body["recent"].as_array().unwrap().len()
}

async fn until_sessions_recorded(c: &reqwest::Client, s: &TestServer, n: usize) -> Duration {
    let started = Instant::now();
    while recorded_sessions(c, s).await < n {
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "the session record was not written within 20 s"
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    started.elapsed()
}

/// A tmpfs mounted for the test, unmounted when dropped.
struct Tmpfs(tempfile::TempDir);

impl Tmpfs {
    fn mount(size: &str) -> Tmpfs {
        let dir = tempfile::tempdir().unwrap();
        run(
            "mount",
            &["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"],
            dir.path(),
        );
        Tmpfs(dir)
    }

    fn resize(&self, size: &str) {
        run(
            "mount",
            &["-o", &format!("remount,size={size}")],
            self.0.path(),
        );
    }

    fn path(&self) -> &Path {
        self.0.path()
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(self.0.path()).status();
    }
}

fn run(cmd: &str, args: &[&str], path: &Path) {
    let out = Command::new(cmd).args(args).arg(path).output().unwrap();
    assert!(
        out.status.success(),
        "{cmd} {args:?} {}: {}",
        path.display(),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn sqlite_url(file: &Path) -> String {
    format!("sqlite://{}", file.display())
}

async fn integrity_check(file: &Path) -> String {
    let pool = sqlx::SqlitePool::connect(&sqlite_url(file)).await.unwrap();
    let check: String = sqlx::query_scalar("PRAGMA integrity_check")
        .fetch_one(&pool)
        .await
        .unwrap();
    pool.close().await;
    check
}

#[tokio::test]
async fn a_full_disk_answers_503_until_space_is_freed_then_writes_recover() {
    bounded(Duration::from_secs(120), async {
        let disk = Tmpfs::mount("512k");
        let file = disk.path().join("t.db");
        let url = sqlite_url(&file);
        let s = crate::start_unlimited(&["--no-default-profiles", "--database-url", &url], &[]);
        let c = client();
        id_of(add_profile(&c, &s, "a", 16.0).await).await;
        id_of(add_profile(&c, &s, "b", 20.0).await).await;
        let first = id_of(calibrate(&c, &s, "u").await).await;

        // Fill the disk with calibrations: every answer is 201 until they are 503.
        let mut stored = 1;
        let mut last = first.clone();
        let resp = loop {
            let resp = calibrate(&c, &s, "u").await;
            if resp.status() != 201 {
                break resp;
            }
            last = id_of(resp).await;
            stored += 1;
            assert!(stored < 5000, "the disk never filled");
        };
        let retry = expect_unavailable(resp).await;
        eprintln!("disk full after {stored} calibrations; Retry-After {retry}");
        let took = until_ready_is(&c, &s, 503, Duration::from_secs(3)).await;
        eprintln!("/readyz unready {took:?} after the first refused write");
        // Every kind of write is refused whole, and reads go on.
        expect_unavailable(calibrate(&c, &s, "u").await).await;
        expect_unavailable(add_profile(&c, &s, "c", 24.0).await).await;
        let del = c
            .delete(s.http(&format!("/v1/calibrations/{first}")))
            .send()
            .await
            .unwrap();
        if del.status() != 204 {
            expect_unavailable(del).await;
            let get = c
                .get(s.http(&format!("/v1/calibrations/{first}")))
                .send()
                .await
                .unwrap();
            assert_eq!(get.status(), 200, "a refused delete deleted nothing");
        }
        // A session that ends now is recorded now if its small record still fits, or
        // waits in the recorder's queue until it does; either way it is not lost. Nor
        // does a small write that fits make the server ready. (A delete frees pages, so
        // it may have gone through: the session streams to another calibration.)
        let before = recorded_sessions(&c, &s).await;
        stream_a_session(&s, &last).await;
        tokio::time::sleep(Duration::from_secs(1)).await;
        assert_eq!(ready(&c, &s).await, 503);

        // Space freed: ready again without any client writing (the readiness probe
        // writes), then every write succeeds, the queued record included.
        disk.resize("16m");
        let took = until_ready_is(&c, &s, 200, Duration::from_secs(10)).await;
        eprintln!("/readyz ready {took:?} after space was freed");
        id_of(calibrate(&c, &s, "u").await).await;
        id_of(add_profile(&c, &s, "c", 24.0).await).await;
        let second = id_of(calibrate(&c, &s, "u").await).await;
        let del = c
            .delete(s.http(&format!("/v1/calibrations/{second}")))
            .send()
            .await
            .unwrap();
        assert_eq!(del.status(), 204);
        let took = until_sessions_recorded(&c, &s, before + 1).await;
        eprintln!("queued session record written {took:?} after readiness");
        drop(s);
        assert_eq!(integrity_check(&file).await, "ok");
    })
    .await;
}

#[tokio::test]
async fn a_write_lock_held_past_the_busy_timeout_answers_503_and_writes_resume() {
    bounded(Duration::from_secs(120), async {
        let s = crate::start_unlimited(&["--no-default-profiles"], &[]);
        let c = client();
        id_of(add_profile(&c, &s, "a", 16.0).await).await;
        id_of(add_profile(&c, &s, "b", 20.0).await).await;
        let cal = id_of(calibrate(&c, &s, "u").await).await;

        // Another process (this one) takes the write lock and keeps it.
        let mut holder =
            <sqlx::SqliteConnection as sqlx::Connection>::connect(&sqlite_url(&s.database_path()))
                .await
                .unwrap();
        sqlx::Executor::execute(&mut holder, "BEGIN IMMEDIATE")
            .await
            .unwrap();

        let started = Instant::now();
        let resp = calibrate(&c, &s, "u").await;
        let took = started.elapsed();
        let retry = expect_unavailable(resp).await;
        eprintln!(
            "write refused after {took:?} (busy timeout {:?}); Retry-After {retry}",
            handfit::store::sqlite::BUSY_TIMEOUT
        );
        assert!(
            took >= handfit::store::sqlite::BUSY_TIMEOUT - Duration::from_millis(200),
            "{took:?}"
        );
        assert!(took < deadline(), "{took:?}");
        assert_eq!(retry, 1, "a held lock is worth retrying soon");
        // Reads go on beside the lock; readiness says writes cannot succeed.
        let get = c
            .get(s.http(&format!("/v1/calibrations/{cal}")))
            .send()
            .await
            .unwrap();
        assert_eq!(get.status(), 200);
        let started = Instant::now();
        assert_eq!(ready(&c, &s).await, 503);
        assert!(
            started.elapsed() < Duration::from_secs(3),
            "{:?}",
            started.elapsed()
        );
        let before = recorded_sessions(&c, &s).await;
        stream_a_session(&s, &cal).await;

        sqlx::Executor::execute(&mut holder, "ROLLBACK")
            .await
            .unwrap();
        let took = until_ready_is(&c, &s, 200, Duration::from_secs(5)).await;
        eprintln!("/readyz ready {took:?} after the lock was released");
        id_of(calibrate(&c, &s, "u").await).await;
        until_sessions_recorded(&c, &s, before + 1).await;
    })
    .await;
}

#[tokio::test]
async fn a_database_file_removed_under_the_server_refuses_writes_until_it_is_back() {
    bounded(Duration::from_secs(60), async {
        let mut s = crate::start_unlimited(&["--no-default-profiles"], &[]);
        let c = client();
        let a = id_of(add_profile(&c, &s, "a", 16.0).await).await;
        let file = s.database_path();
        let kept = file.with_extension("kept");
        std::fs::hard_link(&file, &kept).unwrap();
        std::fs::remove_file(&file).unwrap();
        // Writes would go to a file nobody will open again: refused.
        expect_unavailable(add_profile(&c, &s, "b", 20.0).await).await;
        assert_eq!(ready(&c, &s).await, 503);
        std::fs::rename(&kept, &file).unwrap();
        until_ready_is(&c, &s, 200, Duration::from_secs(5)).await;
        let b = id_of(add_profile(&c, &s, "b", 20.0).await).await;
        s.kill();
        assert_eq!(integrity_check(&file).await, "ok");
        s.restart();
        for id in [a, b] {
            let got = c
                .get(s.http(&format!("/v1/base-persons/{id}")))
                .bearer_auth(&s.admin_token)
                .send()
                .await
                .unwrap();
            assert_eq!(got.status(), 200, "base person {id} lost");
        }
    })
    .await;
}

/// What writers had acknowledged (created, then deleted), the deletes sent whose
/// answer the kill cut off (applied or not: either is right), and how many creations
/// were sent whose answer the kill cut off (their ids are the server's to draw, so
/// only the audit log tells whether they committed).
#[derive(Default, Clone)]
struct Acked {
    created: Vec<(String, String)>,
    deleted: Vec<String>,
    unanswered_deletes: Vec<String>,
    unanswered_creates: usize,
}

/// Four writers until the server dies under them: base persons (`cycle`'s own hand
/// sizes), calibrations (two writers), and deletes of calibrations acknowledged earlier.
async fn write_until_killed(
    s: &mut TestServer,
    base: &str,
    cycle: usize,
    acked: &Arc<Mutex<Acked>>,
) {
    let killed = Arc::new(AtomicBool::new(false));
    let mut writers = Vec::new();
    for w in 0..4usize {
        let (acked, url, token, base, killed) = (
            acked.clone(),
            s.url.clone(),
            s.admin_token.clone(),
            base.to_string(),
            killed.clone(),
        );
        writers.push(tokio::spawn(async move {
            let c = reqwest::Client::builder()
                .timeout(Duration::from_secs(5))
                .build()
                .unwrap();
            for k in 0..10_000usize {
                let (kind, req) = match w {
                    0 => {
                        if k >= 16 {
                            break;
                        }
                        let h = 13.0 + 0.1 * (cycle * 16 + k) as f64;
                        let body = json!({ "profile": formula_profile(&format!("kill-{cycle}-{k}"), h) });
                        ("base-persons", c.post(format!("{url}/v1/base-persons")).bearer_auth(&token).json(&body))
                    }
                    3 => {
                        let victim = {
                            let a = acked.lock().unwrap();
                            a.created
                                .iter()
                                .filter(|(kind, _)| kind == "calibrations")
                                .map(|(_, id)| id.clone())
                                .find(|id| !a.deleted.contains(id) && !a.unanswered_deletes.contains(id))
                        };
                                                let Some(victim) = victim else {
                            if killed.load(Ordering::Relaxed) {
                                break;
                            }
                            tokio::time::sleep(Duration::from_millis(20)).await;
                            continue;
                        };
                        match c.delete(format!("{url}/v1/calibrations/{victim}")).send().await {
                            Ok(r) if r.status() == 204 => acked.lock().unwrap().deleted.push(victim),
                            Ok(r) => panic!("delete refused: {}", r.status()),
                            Err(_) => {
                                acked.lock().unwrap().unanswered_deletes.push(victim);
                                break;
                            }
                        }
                        continue;
                    }
                    _ => {
                        let body = json!({ "user": format!("w{w}-{k}"), "fist": formula_fist(12.0), "mode": { "fixed": base } });
                        ("calibrations", c.post(format!("{url}/v1/calibrations")).json(&body))
                    }
                };
                match req.send().await {
                    Ok(r) if r.status() == 201 => {
                        let Ok(body) = r.json::<Value>().await else {
                            acked.lock().unwrap().unanswered_creates += 1;
                            break;
                        };
                        let id = body["id"].as_str().unwrap().to_string();
                        acked.lock().unwrap().created.push((kind.to_string(), id));
                    }
                    Ok(r) => panic!("write refused: {}", r.status()),
                    Err(_) => {
                        acked.lock().unwrap().unanswered_creates += 1;
                        break;
                    }
                }
            }
        }));
    }
    // Killed once this cycle has more than PER_CYCLE acknowledged creations (so the
    // check is worth something however fast the machine is), and then at a different
    // moment each cycle.
    let before = acked.lock().unwrap().created.len();
    while acked.lock().unwrap().created.len() - before <= PER_CYCLE {
        assert!(
            !writers.iter().all(|w| w.is_finished()),
            "cycle {cycle}: the writers stopped after {} acknowledged creations",
            acked.lock().unwrap().created.len() - before
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let wait = (cycle as u64 * 137) % 700;
    tokio::time::sleep(Duration::from_millis(wait)).await;
    s.kill();
    killed.store(true, Ordering::Relaxed);
    for w in writers {
        w.await.unwrap();
    }
}

async fn check_acked(c: &reqwest::Client, s: &TestServer, acked: &Acked) {
    for (kind, id) in &acked.created {
        let status = c
            .get(s.http(&format!("/v1/{kind}/{id}")))
            .bearer_auth(&s.admin_token)
            .send()
            .await
            .unwrap()
            .status();
        if acked.unanswered_deletes.contains(id) {
            assert!(
                [200, 404].contains(&status.as_u16()),
                "{kind} {id}: {status}"
            );
            continue;
        }
        let deleted = acked.deleted.contains(id);
        let want = if deleted { 404 } else { 200 };
        assert_eq!(
            status, want,
            "acknowledged {kind} {id} (deleted: {deleted})"
        );
    }
}

const KILL_CYCLES: usize = 10;
/// Acknowledged creations each cycle has at least before its kill.
const PER_CYCLE: usize = 10;

/// The database under a server, read directly for what it holds.
enum Database {
    Sqlite(PathBuf),
    Postgres(String),
}

impl Database {
    /// The ids stored in `table` (`calibrations` or `base_persons`).
    async fn ids(&self, table: &str) -> BTreeSet<String> {
        let sql = format!("SELECT id FROM {table}");
        let ids: Vec<String> = match self {
            Database::Sqlite(file) => {
                let pool = sqlx::SqlitePool::connect(&sqlite_url(file)).await.unwrap();
                let ids = sqlx::query_scalar(&sql).fetch_all(&pool).await.unwrap();
                pool.close().await;
                ids
            }
            Database::Postgres(url) => {
                let pool = sqlx::PgPool::connect(url).await.unwrap();
                let ids = sqlx::query_scalar(&sql).fetch_all(&pool).await.unwrap();
                pool.close().await;
                ids
            }
        };
        ids.into_iter().collect()
    }
}

/// The whole audit log, newest first, read a page at a time with `before`.
async fn audit_log(c: &reqwest::Client, s: &TestServer) -> Vec<Value> {
    const PAGE: usize = 1000;
    let mut all: Vec<Value> = Vec::new();
    loop {
        let before = all
            .last()
            .map(|e| format!("&before={}", e["seq"].as_i64().unwrap()))
            .unwrap_or_default();
        let resp = c
            .get(s.http(&format!("/v1/audit?limit={PAGE}{before}")))
            .bearer_auth(&s.admin_token)
            .send()
            .await
            .unwrap();
        assert_eq!(resp.status(), 200);
        let body: Value = resp.json().await.unwrap();
        let page = body["entries"].as_array().unwrap().clone();
        let n = page.len();
        for e in page {
            let seq = e["seq"].as_i64().unwrap();
            if let Some(last) = all.last() {
                assert!(seq < last["seq"].as_i64().unwrap(), "pages out of order");
            }
            all.push(e);
        }
        if n < PAGE {
            return all;
        }
    }
}

/// The audit log against what was acknowledged and what is stored now: every
/// acknowledged creation and delete has exactly one `ok` entry, and an `ok` creation
/// entry exists exactly for what was committed (stored now, or deleted with an `ok`
/// delete entry), so a write the kill cut off has an entry if and only if it
/// committed. Returns (entries checked, writes committed without an answer).
async fn check_audit(
    c: &reqwest::Client,
    s: &TestServer,
    db: &Database,
    acked: &Acked,
) -> (usize, usize) {
    let log = audit_log(c, s).await;
    let kind_of = |action: &str| match action {
        "calibration.create" => Some("calibrations"),
        "base_person.create" => Some("base-persons"),
        _ => None,
    };
    let mut created: BTreeMap<(String, String), usize> = BTreeMap::new();
    let mut deleted: BTreeMap<String, usize> = BTreeMap::new();
    let mut checked = 0;
    for e in log.iter().filter(|e| e["outcome"] == "ok") {
        let action = e["action"].as_str().unwrap();
        let object = || {
            e["object"]
                .as_str()
                .expect("an entry names its object")
                .to_string()
        };
        if let Some(kind) = kind_of(action) {
            *created.entry((kind.to_string(), object())).or_default() += 1;
        } else if action == "calibration.delete" {
            *deleted.entry(object()).or_default() += 1;
        } else {
            continue;
        }
        checked += 1;
    }
    for ((kind, id), n) in &created {
        assert_eq!(*n, 1, "{kind} {id}: {n} ok creation entries");
    }
    for (id, n) in &deleted {
        assert_eq!(*n, 1, "calibration {id}: {n} ok delete entries");
    }
    for (kind, id) in &acked.created {
        assert!(
            created.contains_key(&(kind.clone(), id.clone())),
            "acknowledged {kind} {id} has no ok creation entry"
        );
    }
    for id in &acked.deleted {
        assert!(
            deleted.contains_key(id),
            "acknowledged delete of {id} has no ok entry"
        );
    }
    let stored_calibrations = db.ids("calibrations").await;
    let stored_base_persons = db.ids("base_persons").await;
    let stored = |kind: &str| match kind {
        "calibrations" => &stored_calibrations,
        _ => &stored_base_persons,
    };
    // Both directions: an ok creation entry is of something committed, and everything
    // stored has its entry.
    for (kind, id) in created.keys() {
        let now = stored(kind).contains(id);
        let gone = deleted.contains_key(id);
        assert!(
            now != gone,
            "{kind} {id} has an ok creation entry; stored now: {now}, ok delete entry: {gone}"
        );
    }
    for (kind, ids) in [
        ("calibrations", &stored_calibrations),
        ("base-persons", &stored_base_persons),
    ] {
        for id in ids {
            assert!(
                created.contains_key(&(kind.to_string(), id.clone())),
                "stored {kind} {id} has no ok creation entry"
            );
        }
    }
    for id in deleted.keys() {
        assert!(
            acked.deleted.contains(id) || acked.unanswered_deletes.contains(id),
            "calibration {id} has an ok delete entry but no delete of it was sent"
        );
    }
    let acked_ids: BTreeSet<&(String, String)> = acked.created.iter().collect();
    let unanswered_created = created.keys().filter(|k| !acked_ids.contains(k)).count();
    let unanswered_deleted = acked
        .unanswered_deletes
        .iter()
        .filter(|id| deleted.contains_key(*id))
        .count();
    (checked, unanswered_created + unanswered_deleted)
}

async fn sigkill_cycles(mut s: TestServer, db: Database) {
    let c = client();
    let base = id_of(add_profile(&c, &s, "kill-base", 12.0).await).await;
    let acked: Arc<Mutex<Acked>> = Arc::default();
    acked
        .lock()
        .unwrap()
        .created
        .push(("base-persons".into(), base.clone()));
    let started = Instant::now();
    for cycle in 0..KILL_CYCLES {
        write_until_killed(&mut s, &base, cycle, &acked).await;
        if let Database::Sqlite(file) = &db {
            assert_eq!(integrity_check(file).await, "ok", "cycle {cycle}");
        }
        s.restart();
        let a = acked.lock().unwrap().clone();
        check_acked(&c, &s, &a).await;
    }
    let a = acked.lock().unwrap().clone();
    eprintln!(
        "{KILL_CYCLES} SIGKILL cycles in {:?}: {} creations and {} deletes acknowledged, none lost",
        started.elapsed(),
        a.created.len(),
        a.deleted.len()
    );
    let (checked, committed) = check_audit(&c, &s, &db, &a).await;
    eprintln!(
        "audit log: {checked} ok entries of creations and deletes checked; {} writes left unanswered by the kills (answer cut off or never sent), {committed} of them committed, each with its one entry",
        a.unanswered_creates + a.unanswered_deletes.len()
    );
    assert!(
        a.created.len() > PER_CYCLE * KILL_CYCLES,
        "{}",
        a.created.len()
    );
    assert!(!a.deleted.is_empty());
}

#[tokio::test]
async fn sigkill_during_concurrent_writes_again_and_again_loses_nothing_on_sqlite() {
    bounded(Duration::from_secs(240), async {
        let s = crate::start_unlimited(&["--no-default-profiles"], &[]);
        let file = s.database_path();
        sigkill_cycles(s, Database::Sqlite(file)).await;
    })
    .await;
}

#[tokio::test]
async fn sigkill_during_concurrent_writes_again_and_again_loses_nothing_on_postgres() {
    bounded(Duration::from_secs(240), async {
        let server = pg::server().expect("the fault suite needs PostgreSQL");
        let url = server.fresh_database().await;
        let s = crate::start_unlimited(&["--no-default-profiles", "--database-url", &url], &[]);
        sigkill_cycles(s, Database::Postgres(url)).await;
    })
    .await;
}

/// Writers of calibrations that keep going through faults, recording what was
/// acknowledged and checking every other answer is a prompt 503.
struct Load {
    stop: Arc<AtomicBool>,
    acked: Arc<Mutex<Vec<String>>>,
    refused: Arc<Mutex<usize>>,
    /// The longest any answer took.
    slowest: Arc<Mutex<Duration>>,
    tasks: Vec<tokio::task::JoinHandle<()>>,
}

impl Load {
    fn start(s: &TestServer, writers: usize) -> Load {
        let stop = Arc::new(AtomicBool::new(false));
        let acked: Arc<Mutex<Vec<String>>> = Arc::default();
        let refused: Arc<Mutex<usize>> = Arc::default();
        let slowest: Arc<Mutex<Duration>> = Arc::default();
        let tasks = (0..writers)
            .map(|w| {
                let (stop, acked, refused, slowest, url) = (
                    stop.clone(),
                    acked.clone(),
                    refused.clone(),
                    slowest.clone(),
                    s.url.clone(),
                );
                tokio::spawn(async move {
                    let c = client();
                    let mut k = 0;
                    while !stop.load(Ordering::Relaxed) {
                        k += 1;
                        let started = Instant::now();
                        let resp = c
                            .post(format!("{url}/v1/calibrations"))
                            .json(&json!({ "user": format!("load-{w}-{k}"), "fist": formula_fist(18.0) }))
                            .send()
                            .await
                            .expect("the server answers (it never hangs past the client's 30 s)");
                                                let took = started.elapsed();
                        assert!(took < deadline(), "a write took {took:?}");
                        {
                            let mut slowest = slowest.lock().unwrap();
                            *slowest = (*slowest).max(took);
                        }
                        if resp.status() == 201 {
                            let body: Value = resp.json().await.unwrap();
                            acked.lock().unwrap().push(body["id"].as_str().unwrap().to_string());
                        } else {
                            expect_unavailable(resp).await;
                            *refused.lock().unwrap() += 1;
                            tokio::time::sleep(Duration::from_millis(200)).await;
                        }
                    }
                })
            })
            .collect();
        Load {
            stop,
            acked,
            refused,
            slowest,
            tasks,
        }
    }

    fn acked(&self) -> usize {
        self.acked.lock().unwrap().len()
    }

    /// Stops the writers; what they had acknowledged, and how many were refused.
    async fn finish(self) -> (Vec<String>, usize) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.tasks {
            t.await.unwrap();
        }
        let refused = *self.refused.lock().unwrap();
        eprintln!(
            "slowest answer to a write: {:?}",
            *self.slowest.lock().unwrap()
        );
        (self.acked.lock().unwrap().clone(), refused)
    }
}

async fn until_acked_grows(load: &Load, within: Duration) -> Duration {
    let started = Instant::now();
    let n = load.acked();
    while load.acked() <= n {
        assert!(
            started.elapsed() < within,
            "no write acknowledged within {within:?}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    started.elapsed()
}

async fn all_present(c: &reqwest::Client, s: &TestServer, ids: &[String]) {
    for id in ids {
        let status = c
            .get(s.http(&format!("/v1/calibrations/{id}")))
            .send()
            .await
            .unwrap()
            .status();
        assert_eq!(status, 200, "acknowledged calibration {id} lost");
    }
}

#[tokio::test]
async fn postgres_killed_and_restarted_under_writes_the_server_recovers_by_itself() {
    bounded(Duration::from_secs(240), async {
        let cluster = pg::Cluster::start().expect("the fault suite needs PostgreSQL");
        let url = create_database(&cluster, "killed").await;
        let s = crate::start_unlimited(&["--no-default-profiles", "--database-url", &url], &[]);
        let c = client();
        id_of(add_profile(&c, &s, "a", 16.0).await).await;
        id_of(add_profile(&c, &s, "b", 20.0).await).await;
        let cal = id_of(calibrate(&c, &s, "u").await).await;
        let load = Load::start(&s, 3);
        let mut sessions = recorded_sessions(&c, &s).await;
        for cycle in 0..3 {
            until_acked_grows(&load, Duration::from_secs(10)).await;
            // A session that ends while the database is down is recorded once it is up.
            let ws = open_session(&s, &cal).await;
            cluster.kill();
            let took = until_ready_is(&c, &s, 503, Duration::from_secs(5)).await;
            eprintln!("cycle {cycle}: /readyz unready {took:?} after PostgreSQL was killed");
            close_session(ws).await;
            tokio::time::sleep(Duration::from_secs(2)).await;
            cluster.run();
            let took = until_ready_is(&c, &s, 200, Duration::from_secs(10)).await;
            eprintln!(
                "cycle {cycle}: /readyz ready {took:?} after PostgreSQL accepted connections"
            );
            let took = until_acked_grows(&load, Duration::from_secs(10)).await;
            eprintln!("cycle {cycle}: writes acknowledged again {took:?} after that");
            sessions += 1;
            until_sessions_recorded(&c, &s, sessions).await;
        }
        let (acked, refused) = load.finish().await;
        eprintln!(
            "{} writes acknowledged, {refused} answered 503, none lost",
            acked.len()
        );
        assert!(refused > 0, "the kills refused no write");
        all_present(&c, &s, &acked).await;
    })
    .await;
}

/// Creates database `name` on the cluster; its URL.
async fn create_database(cluster: &pg::Cluster, name: &str) -> String {
    let mut admin = <sqlx::PgConnection as sqlx::Connection>::connect(&cluster.url("postgres"))
        .await
        .unwrap();
    sqlx::Executor::execute(&mut admin, format!("CREATE DATABASE {name}").as_str())
        .await
        .unwrap();
    cluster.url(name)
}

/// A TCP relay to PostgreSQL that can be cut: while cut it forwards nothing either way
/// and holds new connections unanswered, as a network that drops every packet does;
/// healed, it forwards what was held.
struct Relay {
    port: u16,
    cut: tokio::sync::watch::Sender<bool>,
}

impl Relay {
    /// Runs on a thread and runtime of its own, so it relays while the test's own
    /// thread is blocked (starting a server, say).
    fn start(upstream: u16) -> Relay {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        listener.set_nonblocking(true).unwrap();
        let port = listener.local_addr().unwrap().port();
        let (cut, watch) = tokio::sync::watch::channel(false);
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        std::thread::spawn(move || {
            runtime.block_on(async move {
                let listener = tokio::net::TcpListener::from_std(listener).unwrap();
                loop {
                    let Ok((client, _)) = listener.accept().await else {
                        return;
                    };
                    let watch = watch.clone();
                    tokio::spawn(async move {
                        let mut w = watch.clone();
                        let _ = w.wait_for(|cut| !*cut).await;
                        let Ok(server) =
                            tokio::net::TcpStream::connect(("127.0.0.1", upstream)).await
                        else {
                            return;
                        };
                        let (cr, cw) = client.into_split();
                        let (sr, sw) = server.into_split();
                        tokio::spawn(pipe(cr, sw, watch.clone()));
                        tokio::spawn(pipe(sr, cw, watch));
                    });
                }
            })
        });
        Relay { port, cut }
    }

    fn set_cut(&self, cut: bool) {
        self.cut.send_replace(cut);
    }
}

async fn pipe(
    mut from: tokio::net::tcp::OwnedReadHalf,
    mut to: tokio::net::tcp::OwnedWriteHalf,
    mut cut: tokio::sync::watch::Receiver<bool>,
) {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut buf = vec![0u8; 16 * 1024];
    loop {
        // Nothing moves while cut: bytes stay where they are, as in a dropped link.
        if cut.wait_for(|c| !*c).await.is_err() {
            return;
        }
        let n = tokio::select! {
            n = from.read(&mut buf) => n,
            _ = cut.changed() => continue,
        };
        let Ok(n) = n else { return };
        if n == 0 {
            let _ = to.shutdown().await;
            return;
        }
        if cut.wait_for(|c| !*c).await.is_err() || to.write_all(&buf[..n]).await.is_err() {
            return;
        }
    }
}

#[tokio::test]
async fn postgres_cut_off_from_the_server_answers_503_in_time_and_recovers_when_healed() {
    bounded(Duration::from_secs(240), async {
        let cluster = pg::Cluster::start().expect("the fault suite needs PostgreSQL");
        create_database(&cluster, "cut").await;
        let relay = Relay::start(cluster.port);
        let url = format!("postgres://postgres@127.0.0.1:{}/cut", relay.port);
        let s = crate::start_unlimited(&["--no-default-profiles", "--database-url", &url], &[]);
        let c = client();
        id_of(add_profile(&c, &s, "a", 16.0).await).await;
        id_of(add_profile(&c, &s, "b", 20.0).await).await;
        let cal = id_of(calibrate(&c, &s, "u").await).await;
        let load = Load::start(&s, 3);
        for cycle in 0..2 {
            until_acked_grows(&load, Duration::from_secs(10)).await;
            let ws = open_session(&s, &cal).await;
            relay.set_cut(true);
            let cut_at = Instant::now();
            let took = until_ready_is(&c, &s, 503, Duration::from_secs(5)).await;
            eprintln!("cycle {cycle}: /readyz unready {took:?} after the cut");
            // Writes through the cut: a prompt 503 (the load asserts it for its own).
            let started = Instant::now();
            let resp = calibrate(&c, &s, "through-the-cut").await;
            let took = started.elapsed();
            expect_unavailable(resp).await;
            eprintln!("cycle {cycle}: a write during the cut answered 503 after {took:?}");
            assert!(took < deadline(), "{took:?}");
            close_session(ws).await;
            // Long enough for the server-side timeouts to end what the cut left open.
            tokio::time::sleep(Duration::from_secs(10).saturating_sub(cut_at.elapsed())).await;
            relay.set_cut(false);
            let took = until_ready_is(&c, &s, 200, Duration::from_secs(15)).await;
            eprintln!("cycle {cycle}: /readyz ready {took:?} after the network healed");
            until_acked_grows(&load, Duration::from_secs(10)).await;
        }
        let (acked, refused) = load.finish().await;
        eprintln!(
            "{} writes acknowledged, {refused} answered 503, none lost",
            acked.len()
        );
        assert!(refused > 0);
        all_present(&c, &s, &acked).await;
        until_sessions_recorded(&c, &s, 2).await;
    })
    .await;
}
