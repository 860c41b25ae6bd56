//! `--reconnect` of the client tools against a server that is killed (SIGKILL) and
//! started again on the same port and database while they stream: `handfit load` and
//! `handfit replay` open new sessions on the same calibration and go on, every frame is
//! either answered or reported lost in flight, and each drop's gap is reported; without
//! `--reconnect` the same kill fails the run.

use crate::common::TestServer;
use serde_json::Value;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

fn tool(args: &[&str], url: &str) -> Child {
    Command::new(env!("CARGO_BIN_EXE_handfit"))
        .args(args)
        .args(["--url", url])
        .env_remove("HANDFIT_CLIENT_TOKEN")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the tool")
}

struct Finished {
    ok: bool,
    stdout: String,
    stderr: String,
}

fn finish(child: Child) -> Finished {
    let out = child.wait_with_output().unwrap();
    Finished {
        ok: out.status.success(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// Kills the server `after` the tools started and starts it again on the same port
/// and database; returns how long it was away.
/// Kills the server `after` from now and starts it again; when it was killed (Unix
/// milliseconds) and how long it was away.
fn kill_and_restart(server: &mut TestServer, after: Duration) -> (f64, Duration) {
    std::thread::sleep(after);
    let killed_at = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs_f64()
        * 1000.0;
    let t0 = std::time::Instant::now();
    server.restart();
    (killed_at, t0.elapsed())
}

#[test]
fn load_reconnects_through_a_kill_and_reports_what_was_lost() {
    let Some(mut server) =
        TestServer::start_local_only("kills and restarts the server under load", &[], &[])
    else {
        return;
    };
    let common = ["load", "--sessions", "4", "--rate", "100", "--json"];
    let with = tool(
        &[&common[..], &["--seconds", "6", "--reconnect"]].concat(),
        &server.url,
    );
    let without = tool(&[&common[..], &["--seconds", "4"]].concat(), &server.url);
    let (killed_at_ms, away) = kill_and_restart(&mut server, Duration::from_millis(2500));
    let (with, without) = (finish(with), finish(without));

    // Without --reconnect the kill fails the run.
    assert!(!without.ok, "{}\n{}", without.stdout, without.stderr);
    let r: Value = serde_json::from_str(without.stdout.trim()).unwrap();
    assert_eq!(r["broken_sessions"], 4, "{r}");
    assert_eq!(r["reconnects"], Value::Null, "{r}");

    // With it, every session reopened once and went on.
    assert!(with.ok, "{}\n{}", with.stdout, with.stderr);
    let r: Value = serde_json::from_str(with.stdout.trim()).unwrap();
    let s = &r["reconnects"];
    assert_eq!(s["drops"], 4, "{r}");
    assert_eq!(s["sessions"], 4, "{r}");
    assert_eq!(s["reopened"], 4, "{r}");
    assert_eq!(s["not_reopened"], 0, "{r}");
    for k in ["dropped", "reordered", "failed", "broken_sessions"] {
        assert_eq!(r[k], 0, "{k}: {r}");
    }
    // Every frame sent was answered or reported lost in flight at a drop.
    let (sent, answered) = (r["sent"].as_u64().unwrap(), r["answered"].as_u64().unwrap());
    let lost = s["lost_in_flight"].as_u64().unwrap();
    assert_eq!(sent, answered + lost, "{r}");
    let drops = r["interruptions"].as_array().unwrap();
    let per_session_lost: u64 = drops
        .iter()
        .map(|d| d["lost_in_flight"].as_u64().unwrap())
        .sum();
    assert_eq!(per_session_lost, lost, "{r}");
    let away_ms = away.as_secs_f64() * 1000.0;
    for d in drops {
        let gap = d["gap_ms"].as_f64().expect("an answer came after the drop");
        let reopen = d["reopen_ms"].as_f64().unwrap();
        // The answers stopped at least while the reopening took, and the server was
        // away for less than the whole gap (it cannot answer before it is back).
        assert!(gap >= reopen, "{d}");
        assert!(
            gap < away_ms + 3000.0,
            "gap {gap} ms, server away {away_ms} ms: {d}"
        );
        assert!(d["attempts"].as_u64().unwrap() >= 1, "{d}");
        // Noticed after the kill, and before the server was back plus the slack above
        // (by the wall clock: how long the tools took to start does not matter).
        let at = d["at_unix_ms"].as_f64().unwrap();
        assert!(
            (killed_at_ms..killed_at_ms + away_ms + 3000.0).contains(&at),
            "killed at {killed_at_ms} ms: {d}"
        );
        // At 100 Hz the frames due while no session was open are not sent.
        let not_sent = d["not_sent"].as_f64().unwrap();
        assert!((not_sent - reopen / 10.0).abs() <= 2.0, "{d}");
        if let Some(seq) = d["lost_seq"].as_array() {
            let (a, b) = (seq[0].as_u64().unwrap(), seq[1].as_u64().unwrap());
            assert_eq!(b - a + 1, d["lost_in_flight"].as_u64().unwrap(), "{d}");
        }
    }
    // The sessions went on after the drop: more frames than the 2.5 s before it.
    assert!(answered > 4 * 100 * 3, "{r}");
}

#[test]
fn replay_reconnects_through_a_kill_and_goes_on_from_the_next_frame() {
    let Some(mut server) =
        TestServer::start_local_only("kills and restarts the server during a replay", &[], &[])
    else {
        return;
    };
    // About 1300 frames at 250 Hz: some 5 s, the kill comes after 2.
    let replay = tool(
        &[
            "replay",
            "--simulate",
            "--trials",
            "4",
            "--rate",
            "250",
            "--window",
            "8",
            "--estimator",
            "euclidean",
            "--reconnect",
        ],
        &server.url,
    );
    kill_and_restart(&mut server, Duration::from_millis(2000));
    let out = finish(replay);
    assert!(out.ok, "{}", out.stderr);
    // The answers printed: in order, each seq once, and as many as reported.
    let seqs: Vec<u64> = out
        .stdout
        .lines()
        .map(|l| {
            serde_json::from_str::<Value>(l).unwrap()["seq"]
                .as_u64()
                .unwrap()
        })
        .collect();
    assert!(seqs.windows(2).all(|w| w[0] < w[1]), "answers out of order");
    let line = out
        .stderr
        .lines()
        .find(|l| l.contains(" frames streamed to calibration "))
        .unwrap_or_else(|| panic!("no summary: {}", out.stderr));
    // "N frames streamed to calibration ID: A answered, 0 refused, L lost in flight"
    let numbers: Vec<u64> = line
        .split(|c: char| !c.is_ascii_digit())
        .filter_map(|w| w.parse().ok())
        .collect();
    let (total, answered, lost) = (
        numbers[0],
        numbers[numbers.len() - 3],
        numbers[numbers.len() - 1],
    );
    assert_eq!(answered as usize, seqs.len(), "{line}");
    assert_eq!(total, answered + lost, "{line}");
    // The frames not answered are the ones lost in flight: the last seq is the last
    // frame, and every missing seq is accounted for.
    assert_eq!(*seqs.last().unwrap(), total - 1, "{line}");
    let drops: Vec<&str> = out
        .stderr
        .lines()
        .filter(|l| l.starts_with("session 0 dropped at "))
        .collect();
    assert_eq!(drops.len(), 1, "{}", out.stderr);
    assert!(drops[0].contains("reopened in "), "{}", drops[0]);
    assert!(drops[0].contains("answers stopped for "), "{}", drops[0]);
    assert!(
        out.stderr
            .contains("reconnects: 1 drops in 1 sessions, 1 reopened, 0 not"),
        "{}",
        out.stderr
    );
    // The new session was given the estimator asked for (a refusal would have ended
    // the run), and the truth is compared on every answered frame.
    assert!(
        out.stderr.contains("mean absolute joint-angle error"),
        "{}",
        out.stderr
    );
}
