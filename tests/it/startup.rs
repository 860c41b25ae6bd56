//! What a new user is told when something is wrong: `handfit serve` refusing to start
//! (a database folder that is not there, a database URL without its scheme, a host
//! name for an address), a calibration request whose fist is one bare frame, and
//! `handfit replay` against a calibration that does not exist or a server that stops.

use crate::common::{TestServer, expect_refused};
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Standard error of `handfit serve` with these flags, run in `dir`, which must fail
/// to start. One that starts all the same is stopped (and the test failed) after a
/// minute rather than left serving.
pub(crate) fn refused_start(dir: &std::path::Path, args: &[&str]) -> String {
    let mut child = Command::new(env!("CARGO_BIN_EXE_handfit"))
        .args(["serve", "--admin-token", "t", "--no-default-profiles"])
        .args(args)
        .env_remove("HANDFIT_ADDR")
        .env_remove("HANDFIT_DATABASE_URL")
        .env("RUST_LOG", "warn")
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            child.kill().unwrap();
            child.wait().unwrap();
            panic!("handfit serve {args:?} started");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "{args:?}: {stderr}");
    stderr
}

/// `--database-url URL` on a free port.
fn with_database(url: &str) -> [&str; 4] {
    ["--addr", "127.0.0.1:0", "--database-url", url]
}

#[test]
fn a_database_in_a_missing_folder_names_the_folder() {
    let dir = tempfile::tempdir().unwrap();
    let absolute = dir.path().join("nonexistent/dir");
    let url = format!("sqlite://{}/x.db", absolute.display());
    let stderr = refused_start(dir.path(), &with_database(&url));
    assert!(
        stderr.contains(&format!(
            "the database folder {} does not exist",
            absolute.display()
        )),
        "{stderr}"
    );
    assert!(stderr.contains("not folders"), "{stderr}");

    let stderr = refused_start(dir.path(), &with_database("sqlite://no/such/dir/x.db"));
    assert!(
        stderr.contains("the database folder no/such/dir does not exist"),
        "{stderr}"
    );
    // Nothing was made on the way.
    assert!(!dir.path().join("no").exists());
}

#[test]
fn a_database_path_without_a_scheme_is_echoed_whole_with_the_forms_taken() {
    let dir = tempfile::tempdir().unwrap();
    for path in ["handfit.db", "/tmp/x.db"] {
        let stderr = refused_start(dir.path(), &with_database(path));
        assert!(
            stderr.contains(&format!("database URL {path:?} is not understood")),
            "{stderr}"
        );
        assert!(!stderr.contains(":..."), "{stderr}");
        for form in [
            "sqlite://relative.db",
            "sqlite:///absolute.db",
            "postgres://",
        ] {
            assert!(stderr.contains(form), "{form}: {stderr}");
        }
    }
    // A URL of another scheme still shows only its scheme: the rest may be a password.
    let stderr = refused_start(dir.path(), &with_database("mysql://u:secret@h/db"));
    assert!(stderr.contains("\"mysql:...\""), "{stderr}");
    assert!(!stderr.contains("secret"), "{stderr}");
}

#[test]
fn localhost_is_the_loopback_and_other_host_names_get_a_hint() {
    let (line, _) = start_and_stop(&["--addr", "localhost:0"]);
    assert!(
        line.starts_with("handfit listening on http://127.0.0.1:"),
        "{line:?}"
    );

    let dir = tempfile::tempdir().unwrap();
    let stderr = refused_start(dir.path(), &["--addr", "example.invalid:8080"]);
    assert!(
        stderr.contains("expected an IP address and port such as 127.0.0.1:8080"),
        "{stderr}"
    );
    assert!(stderr.contains("localhost:PORT"), "{stderr}");
}

#[tokio::test]
async fn a_fist_of_one_bare_frame_is_told_to_wrap_it() {
    let server = TestServer::start();
    let bare = r#"{"user": "u", "fist": [150.0, 160.0, 170.0, 180.0, 190.0]}"#;
    let short = r#"{"user": "u", "fist": [[150.0, 160.0, 170.0, 180.0]]}"#;
    expect_refused(
        vec![
            (
                "a bare frame",
                bare.into(),
                "expected a frame, a list of 5 numbers: `fist` and `frames` are lists of frames, so a single frame is written [[s1, s2, s3, s4, s5]]",
            ),
            // A frame of the wrong length is still told so, as before.
            ("a short frame", short.into(), "sensor vector 0: expected 5 values, got 4"),
        ],
        || server.post("/v1/calibrations"),
    )
    .await;
}

/// `handfit replay` against `server` with these arguments, its output piped.
fn replay(server: &TestServer, args: &[&str]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_handfit"))
        .arg("replay")
        .args(args)
        .args(["--url", &server.url])
        .env_remove("HANDFIT_CLIENT_TOKEN")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn replay_to_a_missing_calibration_says_what_the_server_said() {
    let server = TestServer::start();
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("frames.csv");
    std::fs::write(&csv, "1,2,3,4,5\n6,7,8,9,10\n").unwrap();
    let out = replay(
        &server,
        &[
            "--calibration",
            "no-such-calibration",
            csv.to_str().unwrap(),
        ],
    )
    .wait_with_output()
    .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("the server refused the stream"), "{stderr}");
    assert!(
        stderr.contains("404 not_found: no calibration with id no-such-calibration"),
        "{stderr}"
    );
    assert!(!stderr.contains("frames streamed"), "{stderr}");
}

/// The numbers of replay's summary line, `N frames streamed to calibration ID: A
/// answered, R refused, L lost in flight`: (N, A, L).
fn summary(stderr: &str) -> (u64, u64, u64) {
    let line = stderr
        .lines()
        .find(|l| l.contains(" frames streamed to calibration "))
        .unwrap_or_else(|| panic!("no summary: {stderr}"));
    let numbers: Vec<u64> = line
        .split(|c: char| !c.is_ascii_digit())
        .filter_map(|w| w.parse().ok())
        .collect();
    let n = numbers.len();
    (numbers[0], numbers[n - 3], numbers[n - 1])
}

#[test]
fn replay_through_a_server_shutdown_reports_the_close_and_the_frames_unanswered() {
    let Some(mut server) = TestServer::start_local_only(
        "stops the server during a replay (and needs the bundled base persons)",
        &[],
        &[],
    ) else {
        return;
    };
    // Some 1300 frames at 50 Hz: the server is stopped once the first answer is out,
    // long before the last frame is due.
    let mut child = replay(&server, &["--simulate", "--trials", "4", "--rate", "50"]);
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut first = String::new();
    stdout.read_line(&mut first).unwrap();
    assert!(first.contains("\"seq\":0"), "{first:?}");
    server.terminate();
    let answers = 1 + stdout.lines().count() as u64;
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    // The run's error is the close, not the failed clean-up that followed it.
    let error = stderr
        .lines()
        .find(|l| l.starts_with("error: "))
        .unwrap_or_else(|| panic!("no error: {stderr}"));
    assert!(
        error.starts_with("error: the server closed the stream: 1001 server shutting down"),
        "{stderr}"
    );
    assert!(error.contains("were sent without an answer"), "{stderr}");
    assert!(stderr.contains("deleting calibration "), "{stderr}");
    let (sent, answered, lost) = summary(&stderr);
    assert_eq!(answered, answers, "{stderr}");
    assert_eq!(sent, answered + lost, "{stderr}");
    assert!(stderr.contains("frames were not sent"), "{stderr}");
    assert!(
        stderr.contains("not reopened: --reconnect was not given"),
        "{stderr}"
    );
}

/// `handfit serve` with these flags on a scratch database, stopped once it says it is
/// listening: that line, and standard error up to then (the start's warnings come
/// before it).
fn start_and_stop(args: &[&str]) -> (String, String) {
    let dir = tempfile::tempdir().unwrap();
    let db = format!("sqlite://{}", dir.path().join("x.db").display());
    let mut child = Command::new(env!("CARGO_BIN_EXE_handfit"))
        .args(["serve", "--admin-token", "t", "--no-default-profiles"])
        .args(["--database-url", &db])
        .args(args)
        .env_remove("HANDFIT_ADDR")
        .env_remove("HANDFIT_CLIENT_TOKENS")
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert!(
        line.starts_with("handfit listening on "),
        "{args:?}: {line:?}"
    );
    child.kill().unwrap();
    let out = child.wait_with_output().unwrap();
    (line, String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn the_open_mode_warns_at_start_only_where_other_machines_can_reach_it() {
    const WARNING: &str = "client endpoints are open";
    let (_, open_to_all) = start_and_stop(&["--addr", "0.0.0.0:0"]);
    assert!(open_to_all.contains(WARNING), "{open_to_all}");
    assert!(open_to_all.contains("--client-tokens"), "{open_to_all}");
    // The loopback is a laptop's own: no warning there.
    let (_, loopback) = start_and_stop(&["--addr", "127.0.0.1:0"]);
    assert!(!loopback.contains(WARNING), "{loopback}");
    // With a client token the mode is not open, whatever the address.
    let (_, closed) = start_and_stop(&["--addr", "0.0.0.0:0", "--client-tokens", "vr:secret"]);
    assert!(!closed.contains(WARNING), "{closed}");
}
