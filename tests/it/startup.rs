//! What a new user is told when something is wrong: `handfit serve` refusing to start
//! (a database folder that is not there, a database URL without its scheme, a host
//! name for an address), a calibration request whose fist is one bare frame, and
//! `handfit replay` against a calibration that does not exist.

use crate::common::{TestServer, expect_problem};
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Standard error of `handfit serve` with these flags, run in `dir`, which must fail
/// to start. One that starts all the same is stopped (and the test failed) after a
/// minute rather than left serving.
fn refused_start(dir: &std::path::Path, args: &[&str]) -> String {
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
    let dir = tempfile::tempdir().unwrap();
    let db = format!("sqlite://{}", dir.path().join("x.db").display());
    let mut child = Command::new(env!("CARGO_BIN_EXE_handfit"))
        .args(["serve", "--admin-token", "t", "--no-default-profiles"])
        .args(["--addr", "localhost:0", "--database-url", &db])
        .env_remove("HANDFIT_ADDR")
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        line.starts_with("handfit listening on http://127.0.0.1:"),
        "{line:?}"
    );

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
    let resp = server
        .post("/v1/calibrations")
        .json(&serde_json::json!({ "user": "u", "fist": [150.0, 160.0, 170.0, 180.0, 190.0] }))
        .send()
        .await
        .unwrap();
    let p = expect_problem(resp, 400, "invalid_input").await;
    let detail = p["detail"].as_str().unwrap();
    assert!(detail.contains("a list of 5 numbers"), "{detail}");
    assert!(detail.contains("`fist`"), "{detail}");
    assert!(detail.contains("[[s1, s2, s3, s4, s5]]"), "{detail}");
    assert!(!detail.contains("expected a sequence"), "{detail}");

    // A frame of the wrong length is still told so, as before.
    let resp = server
        .post("/v1/calibrations")
        .json(&serde_json::json!({ "user": "u", "fist": [[150.0, 160.0, 170.0, 180.0]] }))
        .send()
        .await
        .unwrap();
    let p = expect_problem(resp, 400, "invalid_input").await;
    let detail = p["detail"].as_str().unwrap();
    assert!(
        detail.contains("sensor vector 0: expected 5 values, got 4"),
        "{detail}"
    );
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
}
