//! PostgreSQL for the tests: a fresh, empty database per caller, on the server
//! `HANDFIT_TEST_POSTGRES_URL` names (a role that may `CREATE DATABASE`, e.g.
//! `postgres://postgres@127.0.0.1:5432/postgres`), or else on a throwaway cluster of
//! this test process (`initdb` into a temporary folder, `postgres` on a free port of
//! 127.0.0.1, stopped and deleted when the process exits).
//!
//! The cluster's binaries are the newest of `/usr/lib/postgresql/*/bin` (Debian's
//! `postgresql` package), or those of `HANDFIT_TEST_POSTGRES_BIN`. PostgreSQL refuses
//! to run as root, so as root it runs as the `postgres` user (which the package
//! creates), or `HANDFIT_TEST_POSTGRES_USER`.
//!
//! Without either, tests that need PostgreSQL say `skipped (PostgreSQL not available)`
//! and pass, unless `HANDFIT_TEST_REQUIRE_POSTGRES=1` (as CI sets), when they fail.
#![allow(dead_code)]

use std::io::Write;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

/// A PostgreSQL server to make databases on.
pub struct Server {
    /// URL of a role that may create databases, ending in `/<database>`.
    admin_url: String,
}

/// A throwaway cluster of this process: its folder, port and running postmaster.
pub struct Cluster {
    pub port: u16,
    dir: PathBuf,
    bin: PathBuf,
    user: Option<(u32, u32)>,
    child: Mutex<Option<Child>>,
}

static SHARED: OnceLock<Option<(Server, Option<&'static Cluster>)>> = OnceLock::new();
static NEXT_DB: AtomicU32 = AtomicU32::new(0);

/// The server the tests share, or `None` after saying why the caller is skipped.
pub fn server() -> Option<&'static Server> {
    let shared = SHARED.get_or_init(|| {
        if let Ok(url) = std::env::var("HANDFIT_TEST_POSTGRES_URL")
            && !url.trim().is_empty()
        {
            return Some((
                Server {
                    admin_url: url.trim().to_string(),
                },
                None,
            ));
        }
        let cluster: &'static Cluster = Box::leak(Box::new(Cluster::start()?));
        // Stopped and deleted at exit (the test harness exits through `exit`).
        extern "C" fn stop_shared() {
            if let Some(Some((_, Some(c)))) = SHARED.get() {
                c.stop();
                let _ = std::fs::remove_dir_all(&c.dir);
            }
        }
        unsafe {
            libc::atexit(stop_shared);
        }
        Some((
            Server {
                admin_url: cluster.url("postgres"),
            },
            Some(cluster),
        ))
    });
    match shared {
        Some((server, _)) => Some(server),
        None => {
            skip("PostgreSQL not available");
            None
        }
    }
}

fn required() -> bool {
    std::env::var("HANDFIT_TEST_REQUIRE_POSTGRES").is_ok_and(|v| v == "1")
}

/// Says on standard error, past the harness's capture, that the current test is
/// skipped; fails it instead when PostgreSQL is required.
fn skip(why: &str) {
    let test = std::thread::current().name().unwrap_or("?").to_string();
    assert!(
        !required(),
        "{test}: {why}, and HANDFIT_TEST_REQUIRE_POSTGRES=1"
    );
    let _ = writeln!(std::io::stderr(), "{test}: skipped ({why})");
}

impl Server {
    /// A new empty database; its URL.
    pub async fn fresh_database(&self) -> String {
        let name = format!(
            "handfit_test_{}_{}",
            std::process::id(),
            NEXT_DB.fetch_add(1, Ordering::Relaxed)
        );
        let mut admin = sqlx_connect(&self.admin_url).await;
        sqlx::Executor::execute(&mut admin, format!("CREATE DATABASE \"{name}\"").as_str())
            .await
            .unwrap_or_else(|e| panic!("cannot create database {name}: {e}"));
        let _ = sqlx::Connection::close(admin).await;
        with_database(&self.admin_url, &name)
    }

    /// The admin URL (for tests that inspect a database with their own connection).
    pub fn admin_url(&self) -> &str {
        &self.admin_url
    }
}

async fn sqlx_connect(url: &str) -> sqlx::PgConnection {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        match <sqlx::PgConnection as sqlx::Connection>::connect(url).await {
            Ok(c) => return c,
            Err(e) if Instant::now() > deadline => panic!("cannot connect to {url}: {e}"),
            Err(_) => tokio::time::sleep(Duration::from_millis(100)).await,
        }
    }
}

/// `url` with its database replaced by `name`.
pub fn with_database(url: &str, name: &str) -> String {
    let (base, query) = match url.split_once('?') {
        Some((b, q)) => (b, Some(q)),
        None => (url, None),
    };
    let scheme_end = base.find("://").map(|i| i + 3).unwrap_or(0);
    let base = match base[scheme_end..].find('/') {
        Some(i) => &base[..scheme_end + i],
        None => base,
    };
    match query {
        Some(q) => format!("{base}/{name}?{q}"),
        None => format!("{base}/{name}"),
    }
}

fn bin_dir() -> Option<PathBuf> {
    if let Ok(dir) = std::env::var("HANDFIT_TEST_POSTGRES_BIN") {
        let dir = PathBuf::from(dir);
        assert!(
            dir.join("initdb").exists(),
            "HANDFIT_TEST_POSTGRES_BIN={} has no initdb",
            dir.display()
        );
        return Some(dir);
    }
    let mut found: Vec<(u32, PathBuf)> = std::fs::read_dir("/usr/lib/postgresql")
        .ok()?
        .filter_map(|e| {
            let e = e.ok()?;
            let version: u32 = e.file_name().to_str()?.parse().ok()?;
            let bin = e.path().join("bin");
            bin.join("initdb").exists().then_some((version, bin))
        })
        .collect();
    found.sort();
    found.pop().map(|(_, bin)| bin)
}

/// Uid and gid to run PostgreSQL as: none (ourselves) unless we are root.
fn run_as() -> Option<(u32, u32)> {
    if unsafe { libc::geteuid() } != 0 {
        return None;
    }
    let name = std::env::var("HANDFIT_TEST_POSTGRES_USER").unwrap_or_else(|_| "postgres".into());
    let cname = std::ffi::CString::new(name.clone()).unwrap();
    let pw = unsafe { libc::getpwnam(cname.as_ptr()) };
    assert!(
        !pw.is_null(),
        "running as root, PostgreSQL needs another user, and there is no user {name:?} (set HANDFIT_TEST_POSTGRES_USER)"
    );
    let pw = unsafe { &*pw };
    Some((pw.pw_uid, pw.pw_gid))
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

impl Cluster {
    /// Creates and starts a cluster of our own; `None` when PostgreSQL is not
    /// installed.
    pub fn start() -> Option<Cluster> {
        let bin = bin_dir()?;
        let user = run_as();
        let dir = tempfile::Builder::new()
            .prefix("handfit-pg-")
            .tempdir()
            .unwrap()
            .keep();
        if let Some((uid, gid)) = user {
            std::os::unix::fs::chown(&dir, Some(uid), Some(gid)).unwrap();
        }
        let mut initdb = Command::new(bin.join("initdb"));
        initdb
            .args(["-U", "postgres", "--auth=trust", "--no-sync", "-E", "UTF8"])
            .args(["--locale", "C"])
            .arg("-D")
            .arg(dir.join("data"))
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        if let Some((uid, gid)) = user {
            initdb.uid(uid).gid(gid);
        }
        let out = initdb.output();
        if !out.as_ref().is_ok_and(|o| o.status.success()) {
            let _ = std::fs::remove_dir_all(&dir);
            match out {
                Ok(o) => panic!("initdb failed: {}", String::from_utf8_lossy(&o.stderr)),
                Err(e) => panic!("cannot run initdb: {e}"),
            }
        }
        let cluster = Cluster {
            port: free_port(),
            dir,
            bin,
            user,
            child: Mutex::new(None),
        };
        cluster.run();
        Some(cluster)
    }

    /// A cluster of this test's own (to stop, kill or cut off), or `None` after saying
    /// why the test is skipped.
    pub fn start_or_skip() -> Option<Cluster> {
        let cluster = Cluster::start();
        if cluster.is_none() {
            skip("PostgreSQL is not installed here");
        }
        cluster
    }

    /// URL of `database` as the superuser.
    pub fn url(&self, database: &str) -> String {
        format!("postgres://postgres@127.0.0.1:{}/{database}", self.port)
    }

    pub fn data_dir(&self) -> PathBuf {
        self.dir.join("data")
    }

    /// Starts the postmaster and waits until it accepts connections. Right after a
    /// kill the old backends may still hold the shared memory for a moment; the start
    /// is then tried again.
    pub fn run(&self) {
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            self.spawn();
            match self.wait_ready(deadline) {
                Ok(()) => return,
                Err(status) => {
                    assert!(
                        Instant::now() < deadline,
                        "postgres exited ({status}): {}",
                        self.log()
                    );
                    std::thread::sleep(Duration::from_millis(300));
                }
            }
        }
    }

    fn spawn(&self) {
        let bin = self.bin.join("postgres");
        let data = self.data_dir();
        let port = self.port;
        let user = self.user;
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(self.dir.join("postgres.log"))
            .unwrap();
        // Started from a thread that lives as long as the process: the postmaster is
        // told to quit when the thread that started it ends (the whole process, then).
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut cmd = Command::new(bin);
            cmd.arg("-D")
                .arg(&data)
                .args(["-p", &port.to_string()])
                .args(["-c", "listen_addresses=127.0.0.1"])
                .args(["-c", "unix_socket_directories="])
                .args(["-c", "max_connections=300"])
                .args(["-c", "shared_buffers=32MB"])
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(log);
            if let Some((uid, gid)) = user {
                cmd.uid(uid).gid(gid);
            }
            unsafe {
                cmd.pre_exec(|| {
                    libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGQUIT);
                    Ok(())
                });
            }
            let _ = tx.send(cmd.spawn());
            loop {
                std::thread::park();
            }
        });
        let child = rx.recv().unwrap().expect("start postgres");
        *self.child.lock().unwrap() = Some(child);
    }

    /// Waits until the server accepts connections; its exit status if it stopped.
    fn wait_ready(&self, deadline: Instant) -> Result<(), std::process::ExitStatus> {
        let isready = self.bin.join("pg_isready");
        loop {
            let ok = Command::new(&isready)
                .args([
                    "-h",
                    "127.0.0.1",
                    "-p",
                    &self.port.to_string(),
                    "-U",
                    "postgres",
                ])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status()
                .is_ok_and(|s| s.success());
            if ok {
                return Ok(());
            }
            {
                let mut child = self.child.lock().unwrap();
                if let Some(c) = child.as_mut()
                    && let Ok(Some(status)) = c.try_wait()
                {
                    child.take();
                    return Err(status);
                }
            }
            assert!(
                Instant::now() < deadline,
                "postgres did not accept connections within 60 s: {}",
                self.log()
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// SIGKILL to the postmaster, as a crash: its backends notice and exit, and the
    /// next start runs crash recovery.
    pub fn kill(&self) {
        if let Some(mut child) = self.child.lock().unwrap().take() {
            unsafe {
                libc::kill(child.id() as i32, libc::SIGKILL);
            }
            let _ = child.wait();
            // Backends left behind exit when they notice their postmaster is gone; the
            // next start waits for their shared memory to be released.
        }
    }

    /// Immediate shutdown (SIGQUIT), waited for.
    pub fn stop(&self) {
        if let Some(mut child) = self.child.lock().unwrap().take() {
            unsafe {
                libc::kill(child.id() as i32, libc::SIGQUIT);
            }
            let _ = child.wait();
        }
    }

    /// Where the server logs.
    pub fn log(&self) -> String {
        std::fs::read_to_string(self.dir.join("postgres.log")).unwrap_or_default()
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        self.stop();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}
