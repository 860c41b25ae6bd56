//! Durability and connection faults: a restart keeps every base person and calibration,
//! SIGKILL during a stream of writes loses no acknowledged write and leaves the file
//! sound, a database that cannot be opened stops the start naming the file, a half
//! request head is closed within 10 s, SIGTERM stops the server cleanly.

use crate::common::{TestServer, formula_fist, formula_profile};
use reqwest::Method;
use serde_json::{Value, json};
use std::io::{Read, Write};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

async fn post_profile(
    server: &TestServer,
    name: &str,
    h: f64,
) -> reqwest::Result<reqwest::Response> {
    server
        .admin(Method::POST, "/v1/base-persons")
        .json(&json!({ "profile": formula_profile(name, h) }))
        .send()
        .await
}

async fn get_json(server: &TestServer, path: &str) -> Value {
    let resp = server.get(path).send().await.unwrap();
    assert_eq!(resp.status(), 200, "GET {path}");
    resp.json().await.unwrap()
}

#[tokio::test]
async fn restart_keeps_base_persons_and_calibrations() {
    let Some(mut server) = TestServer::start_local_only(
        "restarts the server and counts every base person",
        &["--no-default-profiles"],
        &[],
    ) else {
        return;
    };
    let mut bases = Vec::new();
    for (i, h) in [16.5, 18.0, 19.5].into_iter().enumerate() {
        let resp = post_profile(&server, &format!("restart-{i}"), h)
            .await
            .unwrap();
        assert_eq!(resp.status(), 201, "{}", resp.text().await.unwrap());
        let body: Value = resp.json().await.unwrap();
        bases.push(body["id"].as_str().unwrap().to_string());
    }
    let mut cals = Vec::new();
    for (user, mode) in [
        ("r1", json!("personalized")),
        ("r2", json!({ "fixed": bases[1] })),
    ] {
        let resp = server
            .post("/v1/calibrations")
            .json(&json!({ "user": user, "fist": formula_fist(17.2), "mode": mode }))
            .send()
            .await
            .unwrap();
        assert_eq!(resp.status(), 201, "{}", resp.text().await.unwrap());
        let body: Value = resp.json().await.unwrap();
        cals.push(body["id"].as_str().unwrap().to_string());
    }
    let mut before = Vec::new();
    for id in &bases {
        before.push(get_json(&server, &format!("/v1/base-persons/{id}")).await);
    }
    for id in &cals {
        before.push(get_json(&server, &format!("/v1/calibrations/{id}")).await);
    }
    let estimate = |server: &TestServer, id: &str| {
        server
            .post(&format!("/v1/calibrations/{id}/estimate"))
            .json(&json!({ "frames": [[60.0, 70.0, 80.0, 90.0, 100.0]] }))
            .send()
    };
    let est_before: Value = estimate(&server, &cals[0])
        .await
        .unwrap()
        .json()
        .await
        .unwrap();

    server.restart();

    let mut after = Vec::new();
    for id in &bases {
        after.push(get_json(&server, &format!("/v1/base-persons/{id}")).await);
    }
    for id in &cals {
        after.push(get_json(&server, &format!("/v1/calibrations/{id}")).await);
    }
    assert_eq!(before, after);
    let est_after: Value = estimate(&server, &cals[0])
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(est_before, est_after);
    let list = get_json(&server, "/v1/base-persons").await;
    assert_eq!(list["base_persons"].as_array().unwrap().len(), 3);
}

/// Four writers (one of base persons, three of calibrations fixed on the base person
/// `fixed`) against `server` until it is killed with SIGKILL, once more than 20 writes
/// are acknowledged; the writes it acknowledged, as `(collection, id)`. The SIGKILL tests of both stores share it.
pub(crate) async fn writes_acknowledged_until_sigkill(
    server: &mut TestServer,
    fixed: &str,
) -> Vec<(String, String)> {
    let acked: Arc<Mutex<Vec<(String, String)>>> = Arc::default();
    let mut writers = Vec::new();
    for w in 0..4u32 {
        let (acked, url, token, fixed) = (
            acked.clone(),
            server.url.clone(),
            server.admin_token.clone(),
            fixed.to_string(),
        );
        writers.push(tokio::spawn(async move {
            let client = reqwest::Client::builder()
                .timeout(Duration::from_secs(5))
                .build()
                .unwrap();
            for k in 0..400u32 {
                let (kind, req) = if w == 0 {
                    // Hand sizes 13.0, 13.1, ... stay apart and in range.
                    let h = 13.0 + 0.1 * k as f64;
                    if h > 29.5 {
                        break;
                    }
                    let body = json!({ "profile": formula_profile(&format!("kill-{k}"), h) });
                    let req = client.post(format!("{url}/v1/base-persons")).bearer_auth(&token);
                    ("base-persons", req.json(&body))
                } else {
                    let body = json!({ "user": format!("w{w}-{k}"), "fist": formula_fist(12.0), "mode": { "fixed": fixed } });
                    ("calibrations", client.post(format!("{url}/v1/calibrations")).json(&body))
                };
                match req.send().await {
                    Ok(resp) if resp.status() == 201 => {
                        let Ok(body) = resp.json::<Value>().await else { break };
                        let id = body["id"].as_str().unwrap().to_string();
                        acked.lock().unwrap().push((kind.to_string(), id));
                    }
                    Ok(resp) => panic!("write refused: {}", resp.status()),
                    Err(_) => break,
                }
            }
        }));
    }
    // Killed once more than 20 writes are acknowledged (so the check is worth something
    // however fast the machine is), a moment later.
    while acked.lock().unwrap().len() <= 20 {
        assert!(
            !writers.iter().all(|w| w.is_finished()),
            "the writers stopped after {} acknowledged writes",
            acked.lock().unwrap().len()
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    server.kill();
    for w in writers {
        w.await.unwrap();
    }
    let acked = acked.lock().unwrap().clone();
    assert!(
        acked.len() > 20,
        "only {} writes acknowledged before the kill",
        acked.len()
    );
    acked
}

/// Restarts `server` and finds every write it acknowledged.
pub(crate) async fn acknowledged_writes_survive_a_restart(
    server: &mut TestServer,
    acked: &[(String, String)],
) {
    server.restart();
    for (kind, id) in acked {
        let resp = server
            .get(&format!("/v1/{kind}/{id}"))
            .bearer_auth(&server.admin_token)
            .send()
            .await
            .unwrap();
        assert_eq!(resp.status(), 200, "acknowledged {kind} {id} lost");
    }
}

#[tokio::test]
async fn sigkill_during_writes_loses_no_acknowledged_write() {
    let Some(mut server) = TestServer::start_local_only(
        "kills the server with SIGKILL and reads its database file",
        &["--no-default-profiles"],
        &[],
    ) else {
        return;
    };
    let a = post_profile(&server, "kill-a", 12.0).await.unwrap();
    assert_eq!(a.status(), 201);
    let a: Value = a.json().await.unwrap();
    let a_id = a["id"].as_str().unwrap().to_string();

    let acked = writes_acknowledged_until_sigkill(&mut server, &a_id).await;

    // The file is sound.
    let db = format!("sqlite://{}", server.database_path().display());
    let pool = sqlx::SqlitePool::connect(&db).await.unwrap();
    let check: String = sqlx::query_scalar("PRAGMA integrity_check")
        .fetch_one(&pool)
        .await
        .unwrap();
    assert_eq!(check, "ok");
    pool.close().await;

    acknowledged_writes_survive_a_restart(&mut server, &acked).await;
}

fn start_fails(database_url: &str) -> String {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_handfit"))
        .args([
            "serve",
            "--addr",
            "127.0.0.1:0",
            "--no-default-profiles",
            "--admin-token",
            "t",
        ])
        .args(["--database-url", database_url])
        .env("RUST_LOG", "warn")
        .output()
        .unwrap();
    assert!(!out.status.success(), "started on {database_url}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(!stdout.contains("listening"), "{stdout}");
    String::from_utf8_lossy(&out.stderr).to_string()
}

#[test]
fn a_database_that_cannot_be_opened_stops_the_start_naming_the_file() {
    if !crate::common::local_only("starts the binary itself on database files it makes") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-such-dir").join("x.db");
    let stderr = start_fails(&format!("sqlite://{}", missing.display()));
    assert!(stderr.contains(&missing.display().to_string()), "{stderr}");

    let garbage = dir.path().join("garbage.db");
    std::fs::write(&garbage, vec![0x42u8; 8192]).unwrap();
    let stderr = start_fails(&format!("sqlite://{}", garbage.display()));
    assert!(stderr.contains(&garbage.display().to_string()), "{stderr}");
    // Nothing was written over it.
    assert_eq!(std::fs::read(&garbage).unwrap(), vec![0x42u8; 8192]);
}

#[test]
fn a_half_request_head_is_closed_within_10_s() {
    let server = TestServer::start();
    let addr = server.url.trim_start_matches("http://").to_string();
    let mut stream = std::net::TcpStream::connect(&addr).unwrap();
    stream
        .write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Slow: ")
        .unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(12)))
        .unwrap();
    let started = Instant::now();
    let mut buf = [0u8; 1024];
    // The server either closes at once or answers 408 and closes; either way the read
    // ends well before our own timeout.
    let mut got = Vec::new();
    loop {
        match stream.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => got.extend_from_slice(&buf[..n]),
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => break,
            Err(e) => panic!("connection still open after {:?}: {e}", started.elapsed()),
        }
    }
    let elapsed = started.elapsed();
    assert!(
        elapsed < Duration::from_secs(10),
        "closed after {elapsed:?}"
    );
    let text = String::from_utf8_lossy(&got);
    assert!(!text.contains("200 OK"), "{text}");
    // A complete request on a new connection is still served.
    let mut ok = std::net::TcpStream::connect(&addr).unwrap();
    ok.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
        .unwrap();
    let mut answer = String::new();
    ok.read_to_string(&mut answer).unwrap();
    assert!(answer.starts_with("HTTP/1.1 200"), "{answer}");
}

#[test]
fn sigterm_stops_the_server_cleanly() {
    let Some(mut server) = TestServer::start_local_only(
        "stops the server with SIGTERM",
        &["--no-default-profiles"],
        &[],
    ) else {
        return;
    };
    let status = server.terminate().expect("a running server");
    assert!(status.success(), "{status:?}");
}
