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
                if let Some(rest) = line.strip_prefix("handfit listening on ") {
                    if let Some(tx) = tx.take() {
                        let _ = tx.send(rest.trim().to_string());
                    }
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
