//! Black-box harness: starts the real `handfit` binary on a free port with its own
//! temporary database, or, when `HANDFIT_TEST_URL` is set, talks to a server started
//! elsewhere (then `HANDFIT_TEST_ADMIN_TOKEN` gives its admin token).
//!
//! The binary prints `handfit listening on http://ADDR` on standard output once bound;
//! that line is how the harness learns the port it got for `--addr 127.0.0.1:0`.
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

pub const ADMIN_TOKEN: &str = "test-admin-token";

pub struct TestServer {
    /// `http://127.0.0.1:PORT`, no trailing slash.
    pub url: String,
    pub admin_token: String,
    pub client: reqwest::Client,
    child: Option<Child>,
    dir: Option<tempfile::TempDir>,
    args: Vec<String>,
    envs: Vec<(String, String)>,
}

impl TestServer {
    /// A server with default settings and an empty database (no default profiles).
    pub fn start() -> TestServer {
        Self::start_with(&["--no-default-profiles"], &[])
    }

    /// A server with extra `serve` flags and environment. With `HANDFIT_TEST_URL` set
    /// the flags cannot be applied; such tests should call [`TestServer::local_only`].
    pub fn start_with(args: &[&str], envs: &[(&str, &str)]) -> TestServer {
        let client = reqwest::Client::builder()
            .timeout(Duration::from_secs(30))
            .build()
            .unwrap();
        if let Ok(url) = std::env::var("HANDFIT_TEST_URL") {
            let admin_token =
                std::env::var("HANDFIT_TEST_ADMIN_TOKEN").unwrap_or_else(|_| ADMIN_TOKEN.into());
            return TestServer {
                url: url.trim_end_matches('/').to_string(),
                admin_token,
                client,
                child: None,
                dir: None,
                args: Vec::new(),
                envs: Vec::new(),
            };
        }
        let dir = tempfile::tempdir().unwrap();
        let mut server = TestServer {
            url: String::new(),
            admin_token: ADMIN_TOKEN.into(),
            client,
            child: None,
            dir: Some(dir),
            args: args.iter().map(|s| s.to_string()).collect(),
            envs: envs
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
        };
        server.spawn("127.0.0.1:0");
        server
    }

    /// True when the server is ours (not `HANDFIT_TEST_URL`), so flags, restarts and
    /// kills are possible.
    pub fn is_local(&self) -> bool {
        self.dir.is_some()
    }

    pub fn database_path(&self) -> PathBuf {
        self.dir
            .as_ref()
            .expect("local server")
            .path()
            .join("handfit.db")
    }

    pub fn ws_url(&self, path: &str) -> String {
        format!("{}{}", self.url.replacen("http", "ws", 1), path)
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
            .env_remove("HANDFIT_ADDR")
            .env_remove("HANDFIT_DATABASE_URL")
            .env_remove("HANDFIT_ADMIN_TOKEN")
            .env_remove("HANDFIT_CLIENT_TOKENS")
            .env_remove("HANDFIT_ALLOWED_ORIGINS")
            .env("RUST_LOG", "warn")
            .current_dir(env!("CARGO_MANIFEST_DIR"))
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

    /// Starts the server again on the same port and database.
    pub fn restart(&mut self) {
        let addr = self.url.trim_start_matches("http://").to_string();
        self.kill();
        self.spawn(&addr);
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
}

impl Drop for TestServer {
    fn drop(&mut self) {
        self.kill();
    }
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

/// A small recording written by formula (no simulator): two motions, three trials of
/// six frames each, sensors rising with time and hand size, angles a fixed blend of
/// them, trials offset a little from each other.
pub fn formula_recording(name: &str, hand_size_cm: f64) -> serde_json::Value {
    let scale = hand_size_cm / 18.0;
    let trials = |gain: f64| {
        (0..3)
            .map(|trial| {
                (0..6)
                    .map(|k| {
                        let t = k as f64 / 5.0;
                        let s: Vec<f64> = (0..5)
                            .map(|i| {
                                gain * scale * (40.0 + 10.0 * i as f64) * t
                                    + 2.0 * trial as f64
                                    + 1.5 * i as f64 * (k % 2) as f64
                            })
                            .collect();
                        let angles: Vec<[f64; 3]> =
                            s.iter().map(|v| [0.6 * v, 0.9 * v, 0.8 * v]).collect();
                        serde_json::json!({ "s": s, "angles": angles })
                    })
                    .collect::<Vec<_>>()
            })
            .collect::<Vec<_>>()
    };
    let fist: Vec<f64> = (0..5)
        .map(|i| 8.0 * hand_size_cm + 5.0 * i as f64)
        .collect();
    serde_json::json!({
        "name": name,
        "hand_size_cm": hand_size_cm,
        "fist": [fist],
        "motions": { "standard": trials(1.6), "tripod": trials(1.0) },
    })
}
