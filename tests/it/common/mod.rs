//! Black-box harness: starts the real `handfit` binary on a free port with its own
//! temporary database, or, when `HANDFIT_TEST_URL` is set, talks to a server started
//! elsewhere (then `HANDFIT_TEST_ADMIN_TOKEN` gives its admin token).
//!
//! The binary prints `handfit listening on http://ADDR` (`https://ADDR` with TLS) on
//! standard output once bound; that line is how the harness learns the port it got for
//! `--addr 127.0.0.1:0`.
//!
//! # Against a server started elsewhere
//!
//! ```sh
//! handfit serve --addr 127.0.0.1:18777 --database-url sqlite:///tmp/bb/x.db --admin-token T \
//!     --fit-rate 0 --estimate-rate 0 &
//! HANDFIT_TEST_URL=http://127.0.0.1:18777 HANDFIT_TEST_ADMIN_TOKEN=T \
//!     cargo test --test it
//! ```
//!
//! The server may already hold data (the bundled synthetic base persons, say), but must
//! run with its default limits, except for the per-client rate limits, which must be
//! off (`--fit-rate 0 --estimate-rate 0`: the suite is one client that makes hundreds
//! of model fits in a few minutes, as no person does; tests/it/limits.rs checks the
//! limits on servers of its own), without client tokens or allowed origins, and must
//! not be used by anyone else during the run. Then:
//! - tests take turns on it, one at a time per test binary (each holds the turn from
//!   [`TestServer::start`] until it drops the server), so counts taken at the start of a
//!   test stay exact while it runs;
//! - each test gives its records names unique to the run ([`unique`]) and hand sizes
//!   that no stored base person has ([`TestServer::free_hand_sizes`]);
//! - whatever base persons and calibrations a test created are deleted when it drops
//!   the server, so the next test finds the server as this one did;
//! - a test that needs its own flags, environment, restarts, kills, a fresh empty
//!   database or the database file starts with [`TestServer::start_local_only`], which
//!   prints `skipped (needs its own server): <reason>` and returns `None` here.

pub mod pg;

use std::collections::BTreeSet;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::{Condvar, Mutex, OnceLock};
use std::time::Duration;

pub const ADMIN_TOKEN: &str = "test-admin-token";

pub struct TestServer {
    /// `http://127.0.0.1:PORT`, no trailing slash.
    pub url: String,
    pub admin_token: String,
    pub client: reqwest::Client,
    child: Option<Child>,
    /// Holds a server of our own's temporary folder (its database) until it drops.
    _dir: Option<tempfile::TempDir>,
    /// The database file of a server of our own (in `dir`, or another server's).
    database: Option<PathBuf>,
    args: Vec<String>,
    envs: Vec<(String, String)>,
    /// What an outside server held when the test began; the rest is deleted on drop.
    before: Option<Holdings>,
    /// This test's turn on an outside server; released after the clean-up.
    _turn: Option<Turn>,
}

impl TestServer {
    /// A server with default settings. Ours has an empty database (no default
    /// profiles); an outside one (`HANDFIT_TEST_URL`) holds whatever it holds, so tests
    /// that use this must not assume an empty database.
    pub fn start() -> TestServer {
        if outside_url().is_some() {
            return Self::outside();
        }
        Self::spawn_local(&["--no-default-profiles"], &[])
    }

    /// A server of our own with these `serve` flags and environment, or `None` (after
    /// saying why on standard error) when the tests run against an outside server,
    /// where flags, environment, restarts, kills and the database file are out of reach.
    pub fn start_local_only(
        reason: &str,
        args: &[&str],
        envs: &[(&str, &str)],
    ) -> Option<TestServer> {
        local_only(reason).then(|| Self::spawn_local(args, envs))
    }

    /// A server of our own with these flags and environment. They cannot be applied
    /// to an outside server, so there this panics: tests that need them call
    /// [`TestServer::start_local_only`].
    pub fn start_with(args: &[&str], envs: &[(&str, &str)]) -> TestServer {
        assert!(
            outside_url().is_none(),
            "start_with cannot apply flags or environment to HANDFIT_TEST_URL; use start_local_only"
        );
        Self::spawn_local(args, envs)
    }

    fn outside() -> TestServer {
        let url = outside_url().expect("HANDFIT_TEST_URL");
        let admin_token =
            std::env::var("HANDFIT_TEST_ADMIN_TOKEN").unwrap_or_else(|_| ADMIN_TOKEN.into());
        let turn = Turn::take();
        let before = Holdings::read(&url, &admin_token);
        TestServer {
            url,
            admin_token,
            client: client(),
            child: None,
            _dir: None,
            database: None,
            args: Vec::new(),
            envs: Vec::new(),
            before: Some(before),
            _turn: Some(turn),
        }
    }

    fn spawn_local(args: &[&str], envs: &[(&str, &str)]) -> TestServer {
        let dir = tempfile::tempdir().unwrap();
        let database = dir.path().join("handfit.db");
        Self::spawn_on(Some(dir), database, args, envs)
    }

    /// A second server of our own on this one's database file, as a replica is.
    pub fn sharing_database(&self, args: &[&str]) -> TestServer {
        Self::spawn_on(None, self.database_path(), args, &[])
    }

    fn spawn_on(
        dir: Option<tempfile::TempDir>,
        database: PathBuf,
        args: &[&str],
        envs: &[(&str, &str)],
    ) -> TestServer {
        let mut server = TestServer {
            url: String::new(),
            admin_token: ADMIN_TOKEN.into(),
            client: client(),
            child: None,
            _dir: dir,
            database: Some(database),
            args: args.iter().map(|s| s.to_string()).collect(),
            envs: envs
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
            before: None,
            _turn: None,
        };
        server.spawn("127.0.0.1:0");
        server
    }

    /// The database file of a server of our own.
    pub fn database_path(&self) -> PathBuf {
        self.database.clone().expect("local server")
    }

    pub fn ws_url(&self, path: &str) -> String {
        format!("{}{}", self.url.replacen("http", "ws", 1), path)
    }

    /// `--fit-rate 0` and `--estimate-rate 0`, each unless the test's flags set it.
    fn limits_off(&self) -> Vec<&'static str> {
        let mut off = Vec::new();
        for flag in ["--fit-rate", "--estimate-rate"] {
            if !self
                .args
                .iter()
                .any(|a| a == flag || a.starts_with(&format!("{flag}=")))
            {
                off.extend([flag, "0"]);
            }
        }
        off
    }

    pub fn http(&self, path: &str) -> String {
        format!("{}{}", self.url, path)
    }

    fn spawn(&mut self, addr: &str) {
        let db = format!("sqlite://{}", self.database_path().display());
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_handfit"));
        cmd.arg("serve")
            .args([
                "--addr",
                addr,
                "--database-url",
                &db,
                "--admin-token",
                ADMIN_TOKEN,
            ])
            .args(&self.args)
            // As a server started elsewhere must run (above): the per-client rate
            // limits off, unless the test sets them (tests/it/limits.rs). The suite is
            // one client writing at the machine's speed; with the limits on, how many
            // writes a test made before its 31st fit would decide whether it passed.
            .args(self.limits_off())
            .env_remove("HANDFIT_ADDR")
            .env_remove("HANDFIT_DATABASE_URL")
            .env_remove("HANDFIT_ADMIN_TOKEN")
            .env_remove("HANDFIT_CLIENT_TOKENS")
            .env_remove("HANDFIT_ALLOWED_ORIGINS")
            .env_remove("HANDFIT_TLS_CERT")
            .env_remove("HANDFIT_TLS_KEY")
            .env("RUST_LOG", "warn")
            // Not the repository: the server must not depend on the folder it runs in.
            .current_dir(std::env::temp_dir())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit());
        for (k, v) in &self.envs {
            cmd.env(k, v);
        }
        let mut child = cmd.spawn().expect("start handfit serve");
        let stdout = child.stdout.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut lines = BufReader::new(stdout).lines();
            let mut tx = Some(tx);
            while let Some(Ok(line)) = lines.next() {
                if let Some(rest) = line.strip_prefix("handfit listening on ")
                    && let Some(tx) = tx.take()
                {
                    let _ = tx.send(rest.trim().to_string());
                }
            }
        });
        let url = rx
            .recv_timeout(Duration::from_secs(60))
            .unwrap_or_else(|_| {
                let status = child.try_wait();
                panic!("handfit serve did not report its address (status {status:?})")
            });
        self.url = url.trim_end_matches('/').to_string();
        self.child = Some(child);
    }

    /// The process id of a server of our own.
    pub fn pid(&self) -> u32 {
        self.child
            .as_ref()
            .expect("a running server of our own")
            .id()
    }

    /// Kills the server with SIGKILL (no chance to flush anything).
    pub fn kill(&mut self) {
        if let Some(mut child) = self.child.take() {
            child.kill().unwrap();
            child.wait().unwrap();
        }
    }

    /// Stops the server with SIGTERM and waits for it; returns its exit status.
    pub fn terminate(&mut self) -> Option<std::process::ExitStatus> {
        let mut child = self.child.take()?;
        unsafe {
            libc::kill(child.id() as i32, libc::SIGTERM);
        }
        for _ in 0..200 {
            if let Some(status) = child.try_wait().unwrap() {
                return Some(status);
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        child.kill().unwrap();
        panic!("handfit serve did not stop within 10 s of SIGTERM");
    }

    /// Starts the server again on the same port and database, with a fresh HTTP
    /// client: the old one's pooled keep-alive connections died with the old process.
    pub fn restart(&mut self) {
        let addr = self
            .url
            .split_once("://")
            .map_or("", |(_, a)| a)
            .to_string();
        self.kill();
        self.spawn(&addr);
        self.client = client();
    }

    pub fn get(&self, path: &str) -> reqwest::RequestBuilder {
        self.client.get(self.http(path))
    }

    pub fn post(&self, path: &str) -> reqwest::RequestBuilder {
        self.client.post(self.http(path))
    }

    pub fn admin(&self, method: reqwest::Method, path: &str) -> reqwest::RequestBuilder {
        self.client
            .request(method, self.http(path))
            .bearer_auth(&self.admin_token)
    }

    /// The text of `GET /metrics`.
    pub async fn metrics_text(&self) -> String {
        let resp = self.get("/metrics").send().await.unwrap();
        assert_eq!(resp.status(), 200);
        resp.text().await.unwrap()
    }

    /// A sample of `GET /metrics` by its name and labels (`name{label="v"}`); `None`
    /// when the server shows no such sample.
    pub async fn metric(&self, name: &str) -> Option<f64> {
        let text = self.metrics_text().await;
        text.lines()
            .find_map(|l| l.strip_prefix(name)?.strip_prefix(' ')?.trim().parse().ok())
    }

    /// `GET path` with the admin token (good on every route), asserting `200`; the body.
    pub async fn get_json(&self, path: &str) -> serde_json::Value {
        let resp = self.admin(reqwest::Method::GET, path).send().await.unwrap();
        let status = resp.status();
        let text = resp.text().await.unwrap();
        assert_eq!(status, 200, "GET {path}: {text}");
        serde_json::from_str(&text).unwrap()
    }

    /// `POST /v1/base-persons` with `body` (`{"recording": ...}` or `{"profile": ...}`),
    /// asserting a `201` ([`expect_created`]); the new id and the body.
    pub async fn add_base_person(&self, body: &serde_json::Value) -> (String, serde_json::Value) {
        let resp = self
            .admin(reqwest::Method::POST, "/v1/base-persons")
            .json(body)
            .send()
            .await
            .unwrap();
        expect_created(resp, "/v1/base-persons").await
    }

    /// A [`formula_profile`] added as a base person; its id.
    pub async fn add_formula_profile(&self, name: &str, hand_size_cm: f64) -> String {
        let body = serde_json::json!({ "profile": formula_profile(name, hand_size_cm) });
        self.add_base_person(&body).await.0
    }
}

impl Drop for TestServer {
    fn drop(&mut self) {
        self.kill();
        if let Some(before) = self.before.take() {
            before.restore(&self.url, &self.admin_token);
        }
    }
}

// ----- running against a server started elsewhere -----

/// `HANDFIT_TEST_URL` without a trailing slash, when set and not empty.
fn outside_url() -> Option<String> {
    std::env::var("HANDFIT_TEST_URL")
        .ok()
        .map(|u| u.trim().trim_end_matches('/').to_string())
        .filter(|u| !u.is_empty())
}

/// True when the tests start their own servers. Otherwise writes `skipped (needs its
/// own server): <reason>` to standard error, past the test harness's capture so the
/// skip shows in the run's output, and returns false.
pub fn local_only(reason: &str) -> bool {
    if outside_url().is_none() {
        return true;
    }
    use std::io::Write;
    let test = std::thread::current().name().unwrap_or("?").to_string();
    let _ = writeln!(
        std::io::stderr(),
        "{test}: skipped (needs its own server): {reason}"
    );
    false
}

/// The tests' HTTP client. An idle kept-alive connection is dropped after 2 s: the server
/// closes one after its header read timeout (5 s by default), and a request sent on a
/// connection just as the server closes it fails with no answer (a test that runs a
/// slow shell step between two requests met exactly that on a loaded machine).
fn client() -> reqwest::Client {
    reqwest::Client::builder()
        .timeout(Duration::from_secs(30))
        .pool_idle_timeout(Duration::from_secs(2))
        .build()
        .unwrap()
}

/// `name` with a suffix drawn once per run of a test binary, so records never collide
/// with those an outside server keeps from earlier runs.
pub fn unique(name: &str) -> String {
    static RUN: OnceLock<String> = OnceLock::new();
    let run = RUN.get_or_init(|| {
        use std::hash::{BuildHasher, Hasher};
        let mut h = std::collections::hash_map::RandomState::new().build_hasher();
        h.write_u32(std::process::id());
        format!("{:08x}", h.finish() as u32)
    });
    format!("{name}-{run}")
}

impl TestServer {
    /// Hand sizes at or near `wanted`, each the first of `h`, `h + 0.3`, `h - 0.3`,
    /// `h + 0.6`, ... (within 10.5 to 29.5 cm) that is at least 0.25 cm from every
    /// stored base person and from the others chosen (the server refuses two base
    /// persons within 0.05 cm). On an empty database they are `wanted` itself.
    pub async fn free_hand_sizes<const N: usize>(&self, wanted: [f64; N]) -> [f64; N] {
        let list = self.get_json("/v1/base-persons").await;
        let mut taken: Vec<f64> = list["base_persons"]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| b["hand_size_cm"].as_f64().unwrap())
            .collect();
        wanted.map(|h| {
            let free = (0..40u32)
                .map(|k| {
                    let step = 0.3 * k.div_ceil(2) as f64;
                    let c = if k % 2 == 1 { h + step } else { h - step };
                    (c * 10.0).round() / 10.0
                })
                .filter(|c| (10.5..=29.5).contains(c))
                .find(|c| taken.iter().all(|t| (t - c).abs() >= 0.25))
                .unwrap_or_else(|| panic!("no free hand size near {h} cm among {taken:?}"));
            taken.push(free);
            free
        })
    }
}

/// One test at a time on an outside server, so counts a test takes stay its own (cargo
/// runs test binaries one after another, the tests of one binary in parallel).
struct Turn;

static TURN: (Mutex<bool>, Condvar) = (Mutex::new(false), Condvar::new());

impl Turn {
    fn take() -> Turn {
        let (busy, freed) = &TURN;
        let mut busy = busy.lock().unwrap_or_else(|e| e.into_inner());
        while *busy {
            busy = freed.wait(busy).unwrap_or_else(|e| e.into_inner());
        }
        *busy = true;
        Turn
    }
}

impl Drop for Turn {
    fn drop(&mut self) {
        let (busy, freed) = &TURN;
        *busy.lock().unwrap_or_else(|e| e.into_inner()) = false;
        freed.notify_one();
    }
}

/// The ids of the base persons and calibrations a server holds.
struct Holdings {
    base_persons: BTreeSet<String>,
    calibrations: BTreeSet<String>,
    /// Stored clients not deleted (a test's clients left behind would end the open
    /// mode for the tests after it).
    clients: BTreeSet<String>,
}

impl Holdings {
    fn read(url: &str, token: &str) -> Holdings {
        let (u, t) = (url.to_string(), token.to_string());
        on_own_runtime(move || async move { Holdings::fetch(&u, &t).await })
            .unwrap_or_else(|e| panic!("cannot read what {url} holds: {e}"))
    }

    async fn fetch(url: &str, token: &str) -> Result<Holdings, String> {
        let client = client();
        let ids = |path: &'static str, key: &'static str| {
            let req = client.get(format!("{url}{path}")).bearer_auth(token);
            async move {
                let resp = req.send().await.map_err(|e| format!("GET {path}: {e}"))?;
                if resp.status() != 200 {
                    return Err(format!("GET {path}: {}", resp.status()));
                }
                let body: serde_json::Value =
                    resp.json().await.map_err(|e| format!("GET {path}: {e}"))?;
                body[key]
                    .as_array()
                    .ok_or_else(|| format!("GET {path}: no {key} list"))?
                    .iter()
                    .map(|x| {
                        x["id"]
                            .as_str()
                            .map(str::to_string)
                            .ok_or_else(|| format!("GET {path}: an item without id"))
                    })
                    .collect::<Result<BTreeSet<String>, String>>()
            }
        };
        let resp = client
            .get(format!("{url}/v1/clients"))
            .bearer_auth(token)
            .send()
            .await
            .map_err(|e| format!("GET /v1/clients: {e}"))?;
        let listed: serde_json::Value = resp
            .json()
            .await
            .map_err(|e| format!("GET /v1/clients: {e}"))?;
        let clients = listed["clients"]
            .as_array()
            .ok_or("GET /v1/clients: no clients list")?
            .iter()
            .filter(|c| c["configured"] == false && c["deleted_at"].is_null())
            .filter_map(|c| c["id"].as_str().map(str::to_string))
            .collect();
        Ok(Holdings {
            base_persons: ids("/v1/base-persons", "base_persons").await?,
            calibrations: ids("/v1/calibrations?limit=1000", "calibrations").await?,
            clients,
        })
    }

    /// Deletes what the server holds now and did not hold at `self`. Never panics (it
    /// runs while a failed test unwinds); a failure is written to standard error.
    fn restore(self, url: &str, token: &str) {
        let (u, t) = (url.to_string(), token.to_string());
        let result = on_own_runtime(move || async move {
            let now = Holdings::fetch(&u, &t).await?;
            let client = client();
            let new_calibrations = now.calibrations.difference(&self.calibrations);
            let new_base_persons = now.base_persons.difference(&self.base_persons);
            let new_clients = now.clients.difference(&self.clients);
            let paths: Vec<String> = new_calibrations
                .map(|id| format!("/v1/calibrations/{id}"))
                .chain(new_base_persons.map(|id| format!("/v1/base-persons/{id}")))
                .chain(new_clients.map(|id| format!("/v1/clients/{id}")))
                .collect();
            for path in paths {
                let resp = client
                    .delete(format!("{u}{path}"))
                    .bearer_auth(&t)
                    .send()
                    .await
                    .map_err(|e| format!("DELETE {path}: {e}"))?;
                if resp.status() != 204 {
                    return Err(format!("DELETE {path}: {}", resp.status()));
                }
            }
            Ok::<(), String>(())
        });
        if let Err(e) = result {
            use std::io::Write;
            let _ = writeln!(std::io::stderr(), "clean-up of {url} failed: {e}");
        }
    }
}

/// Runs `f` to completion on a runtime of its own in a thread of its own, so sync code
/// (start, drop) can talk HTTP whether or not it is inside a test's runtime.
fn on_own_runtime<T, Fut>(f: impl FnOnce() -> Fut + Send + 'static) -> T
where
    T: Send + 'static,
    Fut: std::future::Future<Output = T>,
{
    std::thread::spawn(move || {
        tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap()
            .block_on(f())
    })
    .join()
    .unwrap()
}

// ----- helpers for the REST tests -----

/// Asserts a problem+json answer with that status and code; returns its body.
pub async fn expect_problem(resp: reqwest::Response, status: u16, code: &str) -> serde_json::Value {
    let got = resp.status().as_u16();
    let ct = resp
        .headers()
        .get("content-type")
        .map(|v| v.to_str().unwrap().to_string())
        .unwrap_or_default();
    let text = resp.text().await.unwrap();
    assert_eq!(got, status, "status for body {text}");
    assert_eq!(
        ct, "application/problem+json",
        "content type for body {text}"
    );
    let body: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(body["code"], code, "{text}");
    assert_eq!(body["status"], status, "{text}");
    assert!(
        body["type"].as_str().is_some_and(|t| !t.is_empty()),
        "{text}"
    );
    assert!(
        body["title"].as_str().is_some_and(|t| !t.is_empty()),
        "{text}"
    );
    assert!(
        body["detail"].as_str().is_some_and(|t| !t.is_empty()),
        "{text}"
    );
    body
}

/// A request that must be refused: what it is, its JSON body as text, and a piece of
/// text the problem's detail must contain.
pub type Refusal<'a> = (&'a str, String, &'a str);

/// Sends each case's body as `application/json` with `request` (a fresh builder per
/// case) and asserts it is refused as `400 invalid_input` with a detail that names
/// what is wrong.
pub async fn expect_refused(
    cases: Vec<Refusal<'_>>,
    request: impl Fn() -> reqwest::RequestBuilder,
) {
    for (what, body, needle) in cases {
        let resp = request()
            .header("content-type", "application/json")
            .body(body)
            .send()
            .await
            .unwrap();
        let p = expect_problem(resp, 400, "invalid_input").await;
        let detail = p["detail"].as_str().unwrap();
        assert!(
            detail.contains(needle),
            "{what}: detail {detail:?} lacks {needle:?}"
        );
    }
}

/// Fails when any value in `v` is `null` (a number that was not finite).
pub fn assert_no_null(v: &serde_json::Value, path: &str) {
    match v {
        serde_json::Value::Null => panic!("null at {path}"),
        serde_json::Value::Array(a) => a
            .iter()
            .enumerate()
            .for_each(|(i, x)| assert_no_null(x, &format!("{path}[{i}]"))),
        serde_json::Value::Object(m) => m
            .iter()
            .for_each(|(k, x)| assert_no_null(x, &format!("{path}.{k}"))),
        _ => {}
    }
}

// ----- test data -----
//
// The black-box tests send what a client would, written by formula: small, readable
// JSON that the refusal tables break one field at a time. The tests of accuracy use
// the library's simulator instead (`handfit::sim`).

/// The fist frames of a hand of `h` cm in the formula profiles' terms (normalized):
/// eq 3.1 over formula profiles gives back `h` from it.
pub fn formula_fist(h: f64) -> serde_json::Value {
    serde_json::json!([(0..5)
        .map(|i| 8.0 * h + 5.0 * i as f64)
        .collect::<Vec<f64>>()])
}

/// A fitted profile written by formula (no simulator): two motions whose sample means
/// run from an open hand to `scale` times a fist that grows with hand size, unit
/// covariances, cubics that map a sensor straight to degrees.
pub fn formula_profile(name: &str, hand_size_cm: f64) -> serde_json::Value {
    let fist: Vec<f64> = (0..5)
        .map(|i| 8.0 * hand_size_cm + 5.0 * i as f64)
        .collect();
    let cubic = serde_json::json!({ "coeffs": [0.0, 0.0, 0.8, 1.0], "range": [0.0, 250.0] });
    let finger = serde_json::json!([cubic, cubic]);
    let cov: Vec<Vec<f64>> = (0..5)
        .map(|i| (0..5).map(|j| if i == j { 4.0 } else { 0.5 }).collect())
        .collect();
    let motion = |scale: f64| {
        let points: Vec<serde_json::Value> = (0..25)
            .map(|n| {
                let t = n as f64 / 24.0;
                let mean: Vec<f64> = fist.iter().map(|f| f * scale * t).collect();
                serde_json::json!({ "mean": mean, "cov": cov })
            })
            .collect();
        serde_json::json!({
            "cubics": { "fingers": [finger, finger, finger, finger, finger] },
            "points": points,
            "n_trials": 6,
        })
    };
    serde_json::json!({
        "name": name,
        "hand_size_cm": hand_size_cm,
        "fist": fist,
        "fist_total": fist.iter().sum::<f64>(),
        "motions": { "standard": motion(1.0), "tripod": motion(0.6) },
    })
}

/// A recording written by formula (no simulator): three motions whose frames run
/// along different directions of sensor space (so each motion has its own region and
/// the estimators can tell them apart), eight trials of thirty frames each, sensors
/// growing with hand size, angles a fixed blend of the sensors, and a little
/// deterministic noise between trials; its fist is [`formula_fist`].
pub fn formula_recording(name: &str, hand_size_cm: f64) -> serde_json::Value {
    use serde_json::{Value, json};
    let scale = hand_size_cm / 18.0;
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15 ^ (hand_size_cm * 100.0) as u64;
    let mut noise = move || {
        x = x
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((x >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 6.0
    };
    let directions = [
        ("standard", [1.0, 1.0, 1.0, 1.0, 1.0]),
        ("tripod", [1.0, 0.5, 1.0, 0.5, 1.0]),
        ("lateral_contact", [0.5, 1.0, 0.5, 1.0, 0.5]),
    ];
    let mut motions = serde_json::Map::new();
    for (k, (motion, d)) in directions.iter().enumerate() {
        let trials: Vec<Value> = (0..8)
            .map(|_| {
                let frames: Vec<Value> = (0..30)
                    .map(|n| {
                        let t = n as f64 / 29.0;
                        let s: Vec<f64> =
                            d.iter().map(|di| di * 72.0 * t * scale + noise()).collect();
                        let angles: Vec<[f64; 3]> = s
                            .iter()
                            .map(|si| {
                                let j2 = 0.6 * si + k as f64;
                                [j2 * 2.0 / 3.0, j2, 0.9 * si]
                            })
                            .collect();
                        json!({ "s": s, "angles": angles })
                    })
                    .collect();
                Value::Array(frames)
            })
            .collect();
        motions.insert(motion.to_string(), Value::Array(trials));
    }
    json!({
        "name": name,
        "hand_size_cm": hand_size_cm,
        "fist": formula_fist(hand_size_cm),
        "motions": motions,
    })
}

/// Asserts a `201 Created` whose `Location` is `{collection}/{id}` of the body's `id`
/// and whose body holds no `null`; returns the id and the body.
pub async fn expect_created(
    resp: reqwest::Response,
    collection: &str,
) -> (String, serde_json::Value) {
    let status = resp.status().as_u16();
    let location = resp
        .headers()
        .get("location")
        .map(|v| v.to_str().unwrap().to_string());
    let text = resp.text().await.unwrap();
    assert_eq!(status, 201, "status for body {text}");
    let body: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_no_null(&body, "$");
    let id = body["id"].as_str().expect("an id").to_string();
    assert_eq!(
        location,
        Some(format!("{collection}/{id}")),
        "Location header"
    );
    (id, body)
}

/// A client's end of a stream.
pub type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// How long a test waits for one answer of a stream.
pub const ANSWER_WAIT: Duration = Duration::from_secs(10);

/// The next text answer of a stream as JSON (pings are answered by the client library).
pub async fn answer(ws: &mut Ws) -> serde_json::Value {
    use futures_util::StreamExt;
    use tokio_tungstenite::tungstenite::Message;
    loop {
        let m = tokio::time::timeout(ANSWER_WAIT, ws.next())
            .await
            .expect("an answer in time")
            .expect("stream open")
            .expect("no error");
        match m {
            Message::Text(t) => return serde_json::from_str(t.as_str()).unwrap(),
            Message::Ping(_) | Message::Pong(_) => continue,
            other => panic!("expected a text answer, got {other:?}"),
        }
    }
}

/// Sensor values as the wire has them.
pub fn sensors_json(v: &handfit::estimation::Sensors) -> serde_json::Value {
    serde_json::json!(v.iter().copied().collect::<Vec<f64>>())
}

/// The calibration request of a simulated user wearing a glove of its own, as a real
/// client sends it: a raw fist of three frames and the 0/30/60/90-degree samples.
pub fn raw_calibration(
    user: &str,
    person: &handfit::sim::SimPerson,
    mode: &str,
    seed: u64,
) -> serde_json::Value {
    let samples = person.normalization_samples(seed);
    let fist = person.fist(3, seed + 1);
    serde_json::json!({
        "user": user,
        "fist": fist.iter().map(|f| sensors_json(&f.raw)).collect::<Vec<_>>(),
        "normalization": { "samples": {
            "0": sensors_json(&samples[0]), "30": sensors_json(&samples[1]),
            "60": sensors_json(&samples[2]), "90": sensors_json(&samples[3]),
        }},
        "mode": mode,
    })
}

/// A base person of its own near `hand_size_cm` (a free size of the server's) and a
/// calibration fixed to it, so the model is the same whatever else the server holds;
/// returns the calibration's id and its created answer.
pub async fn fixed_calibration(
    server: &TestServer,
    hand_size_cm: f64,
) -> (String, serde_json::Value) {
    fixed_calibration_as(server, hand_size_cm, &server.admin_token).await
}

/// [`fixed_calibration`], the calibration made with `token` (so owned by its principal).
pub async fn fixed_calibration_as(
    server: &TestServer,
    hand_size_cm: f64,
    token: &str,
) -> (String, serde_json::Value) {
    use serde_json::json;
    let [h] = server.free_hand_sizes([hand_size_cm]).await;
    let res = server
        .admin(reqwest::Method::POST, "/v1/base-persons")
        .json(&json!({ "recording": formula_recording(&unique(&format!("fixed-{h}")), h) }))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 201, "{}", res.text().await.unwrap());
    let base: serde_json::Value = res.json().await.unwrap();
    let res = server
        .post("/v1/calibrations")
        .bearer_auth(token)
        .json(&json!({
            "user": unique("u"),
            "fist": formula_fist(h),
            "mode": { "fixed": base["id"] },
        }))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 201, "{}", res.text().await.unwrap());
    let created: serde_json::Value = res.json().await.unwrap();
    (created["id"].as_str().unwrap().to_string(), created)
}
