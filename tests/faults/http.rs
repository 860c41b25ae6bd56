//! HTTP and WebSocket faults: bodies that stall, trickle or stop short of their
//! `Content-Length` are answered 408 and closed within their deadline, with the bytes
//! they held given back; bodies past the in-flight budget get 503; a WebSocket upgrade
//! that stalls at any point is closed; a closed session's place is free at once.
//!
//! Clients here write raw bytes on TCP, as a misbehaving one would. When the server
//! closes a connection whose request it has not read to the end, the kernel may reset
//! it and the client may lose the answer, so answers are counted on the server's own
//! `handfit_errors_total{code}` as well as read where they arrive.

use crate::common::{TestServer, formula_fist, formula_recording, unique};
use futures_util::{SinkExt, StreamExt};
use serde_json::{Value, json};
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::protocol::CloseFrame;
use tokio_tungstenite::tungstenite::protocol::frame::coding::CloseCode;

fn host(server: &TestServer) -> String {
    server.url.trim_start_matches("http://").to_string()
}

async fn metrics(server: &TestServer) -> String {
    server
        .get("/metrics")
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap()
}

/// The value of the sample named `name` exactly (labels included), 0 when absent.
async fn metric(server: &TestServer, name: &str) -> f64 {
    metrics(server)
        .await
        .lines()
        .find_map(|l| l.strip_prefix(name)?.strip_prefix(' ')?.trim().parse().ok())
        .unwrap_or(0.0)
}

async fn rss_mib(server: &TestServer) -> f64 {
    metric(server, "process_resident_memory_bytes").await / (1024.0 * 1024.0)
}

/// What a raw connection got before it ended: the status line's code when an answer
/// arrived, the bytes read, and how long after `since` it ended.
struct Ended {
    status: Option<u16>,
    text: String,
    bytes: Vec<u8>,
    after: Duration,
}

/// Reads until the server closes (EOF or reset), for at most `within`.
async fn read_until_closed(
    mut r: impl AsyncReadExt + Unpin,
    since: Instant,
    within: Duration,
) -> Ended {
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    let read_all = async {
        loop {
            match r.read(&mut buf).await {
                Ok(0) | Err(_) => break,
                Ok(n) => got.extend_from_slice(&buf[..n]),
            }
        }
    };
    tokio::time::timeout(within, read_all)
        .await
        .expect("the server did not close the connection in time");
    let text = String::from_utf8_lossy(&got).into_owned();
    let status = text
        .strip_prefix("HTTP/1.1 ")
        .and_then(|t| t.get(..3))
        .and_then(|c| c.parse().ok());
    Ended {
        status,
        text,
        bytes: got,
        after: since.elapsed(),
    }
}

fn post_head(path: &str, length: Option<usize>) -> String {
    let framing = match length {
        Some(n) => format!("Content-Length: {n}"),
        None => "Transfer-Encoding: chunked".to_string(),
    };
    format!(
        "POST {path} HTTP/1.1\r\nHost: test\r\nAuthorization: Bearer {}\r\nContent-Type: application/json\r\n{framing}\r\n\r\n",
        crate::common::ADMIN_TOKEN
    )
}

/// Sends `head`, then `first` at once, then one byte of `trickle` a second (none when
/// empty) until the server closes; what the connection got.
async fn slow_request(addr: String, head: String, first: Vec<u8>, trickle: bool) -> Ended {
    let stream = TcpStream::connect(&addr).await.unwrap();
    let (r, mut w) = stream.into_split();
    let since = Instant::now();
    let writer = tokio::spawn(async move {
        if w.write_all(head.as_bytes()).await.is_err() || w.write_all(&first).await.is_err() {
            return;
        }
        if trickle {
            loop {
                tokio::time::sleep(Duration::from_secs(1)).await;
                if w.write_all(b" ").await.is_err() {
                    return;
                }
            }
        }
        // Stalled: keep the write half open until the server closes.
        std::future::pending::<()>().await;
    });
    let ended = read_until_closed(r, since, Duration::from_secs(30)).await;
    writer.abort();
    ended
}

fn assert_request_timeout(what: &str, e: &Ended, says: &str) {
    if let Some(status) = e.status {
        assert_eq!(status, 408, "{what}: {}", e.text);
        assert!(
            e.text.contains("application/problem+json")
                && e.text.contains("\"code\":\"request_timeout\"")
                && e.text.contains(says),
            "{what}: {}",
            e.text
        );
    }
}

/// Trickled at 1 byte/s, stalled after a few bytes, a chunked body that never ends,
/// and a body stopping short of its `Content-Length`: each answered 408 once the 5 s
/// grace is over and the rate is below `--body-min-rate`, its connection closed, well
/// before the whole-body deadline. A body sent fast that then stalls is cut at the
/// deadline.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stalled_and_trickled_bodies_are_answered_408_and_closed() {
    let server = crate::start_unlimited(
        &["--no-default-profiles", "--body-read-timeout", "12s"],
        &[],
    );
    let addr = host(&server);
    let path = "/v1/calibrations";
    let mut slow = Vec::new();
    for _ in 0..50 {
        slow.push(tokio::spawn(slow_request(
            addr.clone(),
            post_head(path, Some(1000)),
            b"{".to_vec(),
            true,
        )));
    }
    let short = tokio::spawn(slow_request(
        addr.clone(),
        post_head(path, Some(100)),
        b"{\"user\": \"u\"".to_vec(),
        false,
    ));
    let chunked = tokio::spawn(slow_request(
        addr.clone(),
        post_head(path, None),
        b"5\r\n{\"use\r\n".to_vec(),
        false,
    ));
    let big = 1024 * 1024;
    let fast_then_stalled = tokio::spawn(slow_request(
        addr.clone(),
        post_head(path, Some(big)),
        vec![b' '; big - 1],
        false,
    ));

    let mut slowest = Duration::ZERO;
    for (what, task) in slow
        .into_iter()
        .map(|t| ("trickled", t))
        .chain([("short", short), ("chunked", chunked)])
    {
        let e = task.await.unwrap();
        assert_request_timeout(what, &e, "slower than 1024 bytes per second");
        assert!(
            e.after >= Duration::from_millis(4500) && e.after < Duration::from_secs(9),
            "{what}: closed after {:?}, expected just past the 5 s grace",
            e.after
        );
        slowest = slowest.max(e.after);
    }
    let e = fast_then_stalled.await.unwrap();
    assert_request_timeout("fast then stalled", &e, "did not arrive within 12s");
    assert!(
        e.after >= Duration::from_millis(11_500) && e.after < Duration::from_secs(16),
        "fast then stalled: closed after {:?}, expected at the 12 s deadline",
        e.after
    );
    let timeouts = metric(&server, "handfit_errors_total{code=\"request_timeout\"}").await;
    assert_eq!(timeouts, 53.0, "every cut-off body answered 408");
    assert_eq!(
        metric(&server, "handfit_request_body_bytes_held").await,
        0.0
    );
    eprintln!(
        "52 slow bodies closed by {slowest:?}; the stalled 1 MiB one after {:?}",
        e.after
    );
}

/// Twenty connections each send 8 MiB - 1 bytes of an 8 MiB body and stall: the first
/// that fit the 64 MiB in-flight budget are held until the deadline (408), the others
/// are refused at once (503); the bytes held never pass the budget, and once all are
/// closed none are held and resident memory is back near where it was.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bodies_past_the_inflight_budget_get_503_and_memory_comes_back() {
    let server =
        crate::start_unlimited(&["--no-default-profiles", "--body-read-timeout", "6s"], &[]);
    let addr = host(&server);
    // One body through first, so buffers that live for the whole run are counted in
    // the baseline.
    let warm = server
        .admin(reqwest::Method::POST, "/v1/base-persons")
        .json(&json!({ "recording": formula_recording("warm-up", 17.0) }))
        .send()
        .await
        .unwrap();
    assert_eq!(warm.status(), 201);
    let before = rss_mib(&server).await;
    let limit = 8 * 1024 * 1024;
    let started = Instant::now();
    let tasks: Vec<_> = (0..20)
        .map(|_| {
            tokio::spawn(slow_request(
                addr.clone(),
                post_head("/v1/base-persons", Some(limit)),
                vec![b' '; limit - 1],
                false,
            ))
        })
        .collect();
    let mut peak_held = 0.0f64;
    let mut peak_rss = before;
    while !tasks.iter().all(|t| t.is_finished()) {
        peak_held = peak_held.max(metric(&server, "handfit_request_body_bytes_held").await);
        peak_rss = peak_rss.max(rss_mib(&server).await);
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "not closed in time"
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    for t in tasks {
        let e = t.await.unwrap();
        assert!(
            e.after < Duration::from_secs(10),
            "closed after {:?}, past the 6 s deadline",
            e.after
        );
        if let Some(status) = e.status {
            assert!(status == 408 || status == 503, "{}", e.text);
        }
    }
    let refused = metric(&server, "handfit_errors_total{code=\"unavailable\"}").await;
    let timed_out = metric(&server, "handfit_errors_total{code=\"request_timeout\"}").await;
    assert_eq!(refused + timed_out, 20.0, "503 {refused}, 408 {timed_out}");
    assert!(
        refused >= 10.0 && timed_out >= 1.0,
        "503 {refused}, 408 {timed_out}"
    );
    let budget = 64.0 * 1024.0 * 1024.0;
    assert!(peak_held <= budget, "held {peak_held} bytes at the peak");
    assert_eq!(
        metric(&server, "handfit_request_body_bytes_held").await,
        0.0
    );
    // The allocator may keep some of what was freed; what matters is that the bodies
    // are not still held (before the bound, 20 stalled bodies kept ~120 MiB).
    let mut after = rss_mib(&server).await;
    for _ in 0..20 {
        if after - before < 24.0 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(250)).await;
        after = rss_mib(&server).await;
    }
    eprintln!(
        "resident memory {before:.1} MiB before, {peak_rss:.1} MiB at the peak, {after:.1} MiB after; \
         bytes held at the peak {:.1} MiB; 503 {refused}, 408 {timed_out}; all closed after {:?}",
        peak_held / (1024.0 * 1024.0),
        started.elapsed()
    );
    assert!(
        after - before < 24.0,
        "resident memory {before:.1} MiB before, {after:.1} MiB after"
    );
}

/// A body that would take the bytes in flight past `--inflight-body-limit` is answered
/// 503 `unavailable` with `Retry-After`, as problem+json; once the bytes are given
/// back, the same request goes through.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_body_past_the_inflight_budget_is_answered_503_with_retry_after() {
    let mib = 1024 * 1024;
    let server = crate::start_unlimited(
        &[
            "--no-default-profiles",
            "--body-limit",
            &mib.to_string(),
            "--inflight-body-limit",
            &mib.to_string(),
        ],
        &[],
    );
    let mut holder = TcpStream::connect(host(&server)).await.unwrap();
    holder
        .write_all(post_head("/v1/base-persons", Some(mib)).as_bytes())
        .await
        .unwrap();
    holder.write_all(&vec![b' '; mib - 1000]).await.unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    while metric(&server, "handfit_request_body_bytes_held").await < (mib - 1000) as f64 {
        assert!(Instant::now() < deadline, "the held body was not read");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let body = json!({ "name": "x".repeat(1900) }).to_string();
    let send = || {
        server
            .admin(reqwest::Method::PATCH, "/v1/base-persons/none")
            .header("content-type", "application/json")
            .body(body.clone())
            .send()
    };
    let res = send().await.unwrap();
    assert_eq!(res.status(), 503);
    assert_eq!(res.headers()["retry-after"], "1");
    assert_eq!(res.headers()["content-type"], "application/problem+json");
    let problem: Value = res.json().await.unwrap();
    assert_eq!(problem["code"], "unavailable", "{problem}");
    drop(holder);
    let deadline = Instant::now() + Duration::from_secs(10);
    while metric(&server, "handfit_request_body_bytes_held").await > 0.0 {
        assert!(Instant::now() < deadline, "the bytes were not given back");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let res = send().await.unwrap();
    assert!(
        res.status() == 400 || res.status() == 404,
        "read and checked now: {}",
        res.status()
    );
}

/// A base person of its own and a calibration fixed to it; the calibration id.
async fn calibration(server: &TestServer) -> String {
    let res = server
        .admin(reqwest::Method::POST, "/v1/base-persons")
        .json(&json!({ "recording": formula_recording(&unique("base"), 17.0) }))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 201, "{}", res.text().await.unwrap());
    let base: Value = res.json().await.unwrap();
    let res = server
        .post("/v1/calibrations")
        .json(&json!({
            "user": unique("u"),
            "fist": formula_fist(17.0),
            "mode": { "fixed": base["id"] },
        }))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 201, "{}", res.text().await.unwrap());
    res.json::<Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string()
}

fn upgrade_head(id: &str) -> String {
    format!(
        "GET /v1/calibrations/{id}/stream HTTP/1.1\r\nHost: test\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
    )
}

/// Opens a WebSocket by hand and returns the stream once the 101 head is read.
async fn upgraded(server: &TestServer, id: &str) -> TcpStream {
    let mut s = TcpStream::connect(host(server)).await.unwrap();
    s.write_all(upgrade_head(id).as_bytes()).await.unwrap();
    let mut head = Vec::new();
    let mut byte = [0u8; 1];
    while !head.ends_with(b"\r\n\r\n") {
        s.read_exact(&mut byte).await.unwrap();
        head.push(byte[0]);
    }
    let head = String::from_utf8_lossy(&head);
    assert!(head.starts_with("HTTP/1.1 101"), "{head}");
    s
}

/// An upgrade request head cut short is closed at `--header-read-timeout`; an upgraded
/// socket that stays silent, one that stalls in the middle of a frame, and one that
/// trickles a message are each closed with 1008 after twice `--ws-idle-timeout`, and
/// their places freed.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stalled_websocket_upgrades_are_closed() {
    let server = crate::start_unlimited(
        &[
            "--no-default-profiles",
            "--ws-idle-timeout",
            "1s",
            "--header-read-timeout",
            "1s",
        ],
        &[],
    );
    let id = calibration(&server).await;

    let mut half = TcpStream::connect(host(&server)).await.unwrap();
    let head = upgrade_head(&id);
    half.write_all(&head.as_bytes()[..head.len() / 2])
        .await
        .unwrap();
    let since = Instant::now();
    let e = read_until_closed(half, since, Duration::from_secs(5)).await;
    assert!(
        e.after < Duration::from_secs(3),
        "half a head: {:?}",
        e.after
    );

    let silent = upgraded(&server, &id).await;
    let mut partial = upgraded(&server, &id).await;
    // A masked text frame of 5 bytes: its first two header bytes only.
    partial.write_all(&[0x81, 0x85]).await.unwrap();
    let mut trickle = upgraded(&server, &id).await;
    // A masked text frame of 60000 bytes, sent a byte every 200 ms.
    trickle
        .write_all(&[0x81, 0xFE, 0xEA, 0x60, 1, 2, 3, 4])
        .await
        .unwrap();
    let since = Instant::now();
    let trickling = tokio::spawn(async move {
        let (r, mut w) = trickle.into_split();
        let writer = tokio::spawn(async move {
            loop {
                tokio::time::sleep(Duration::from_millis(200)).await;
                if w.write_all(b"x").await.is_err() {
                    return;
                }
            }
        });
        let e = read_until_closed(r, since, Duration::from_secs(10)).await;
        writer.abort();
        e
    });
    for (what, e) in [
        (
            "silent",
            read_until_closed(silent, since, Duration::from_secs(10)).await,
        ),
        (
            "partial frame",
            read_until_closed(partial, since, Duration::from_secs(10)).await,
        ),
        ("trickled message", trickling.await.unwrap()),
    ] {
        assert!(
            e.after >= Duration::from_millis(1800) && e.after < Duration::from_secs(5),
            "{what}: closed after {:?}, expected at twice the 1 s idle timeout",
            e.after
        );
        // A close frame (0x88) carrying 1008 (0x03F0).
        assert!(
            e.bytes
                .windows(4)
                .any(|w| w[0] == 0x88 && w[2..] == [0x03, 0xF0]),
            "{what}: no close 1008 in {:?}",
            e.bytes
        );
    }
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let sessions: Value = server
            .admin(reqwest::Method::GET, "/v1/sessions")
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        let recent = sessions["recent"].as_array().unwrap();
        if sessions["live"].as_array().unwrap().is_empty() && recent.len() == 3 {
            assert!(recent.iter().all(|r| r["close_code"] == 1008), "{sessions}");
            break;
        }
        assert!(Instant::now() < deadline, "{sessions}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// With `--max-sessions 5` and never more than one session open, 100 back-to-back
/// reconnects are all admitted at their first try (a closed session's place is freed
/// before its record is written), and all 100 records are written after.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hundred_back_to_back_reconnects_with_max_sessions_5_are_all_admitted() {
    let server = crate::start_unlimited(&["--no-default-profiles", "--max-sessions", "5"], &[]);
    let id = calibration(&server).await;
    let url = server.ws_url(&format!("/v1/calibrations/{id}/stream"));
    let started = Instant::now();
    let mut refused = Vec::new();
    for i in 0..100u64 {
        let connect = tokio_tungstenite::connect_async(url.as_str());
        let mut ws = match tokio::time::timeout(Duration::from_secs(10), connect)
            .await
            .expect("connect in time")
        {
            Ok((ws, _)) => ws,
            Err(e) => {
                refused.push(format!("{i}: {e}"));
                continue;
            }
        };
        ws.send(Message::text(
            json!({"seq": i, "s": [20.0, 25.0, 30.0, 35.0, 40.0]}).to_string(),
        ))
        .await
        .unwrap();
        let answer = tokio::time::timeout(Duration::from_secs(10), ws.next())
            .await
            .unwrap()
            .unwrap()
            .unwrap();
        let answer: Value = serde_json::from_str(answer.to_text().unwrap()).unwrap();
        assert_eq!(answer["seq"], i, "{answer}");
        ws.close(Some(CloseFrame {
            code: CloseCode::Normal,
            reason: "".into(),
        }))
        .await
        .unwrap();
        // Until the server's answering close frame, or the end of the stream.
        while let Ok(Some(Ok(_))) = tokio::time::timeout(Duration::from_secs(10), ws.next()).await {
        }
    }
    let took = started.elapsed();
    assert!(refused.is_empty(), "refused: {refused:?}");
    assert!(took < Duration::from_secs(60), "{took:?}");
    let deadline = Instant::now() + Duration::from_secs(10);
    while metric(&server, "handfit_session_records_written_total").await < 100.0 {
        assert!(
            Instant::now() < deadline,
            "the records were not all written"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert_eq!(
        metric(&server, "handfit_session_records_dropped_total").await,
        0.0
    );
    assert_eq!(metric(&server, "handfit_sessions_open").await, 0.0);
    let sessions: Value = server
        .admin(reqwest::Method::GET, "/v1/sessions?limit=1000")
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let recent = sessions["recent"].as_array().unwrap();
    assert_eq!(recent.len(), 100);
    assert!(
        recent
            .iter()
            .all(|r| r["frames"] == 1 && r["close_code"] == 1000)
    );
    eprintln!("100 reconnects in {took:?}, none refused");
}

/// A head past 64 KiB (many headers, one huge header, a huge request target) is
/// refused by hyper with 431 before the application sees it, and its connection
/// closed; a head just under the limit is served.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn oversized_heads_are_answered_431_and_closed() {
    let server = crate::start_unlimited(&["--no-default-profiles"], &[]);
    let send = |head: String| {
        let addr = host(&server);
        async move {
            let mut s = TcpStream::connect(addr).await.unwrap();
            let since = Instant::now();
            let _ = s.write_all(head.as_bytes()).await;
            read_until_closed(s, since, Duration::from_secs(10)).await
        }
    };
    let many: String = (0..1000).map(|i| format!("X-{i}: y\r\n")).collect();
    for (what, head) in [
        (
            "1000 headers",
            format!("GET /healthz HTTP/1.1\r\nHost: a\r\n{many}\r\n"),
        ),
        (
            "a 500 KB header",
            format!(
                "GET /healthz HTTP/1.1\r\nHost: a\r\nX: {}\r\n\r\n",
                "a".repeat(500_000)
            ),
        ),
        (
            "a 100 KB target",
            format!("GET /{} HTTP/1.1\r\nHost: a\r\n\r\n", "a".repeat(100_000)),
        ),
    ] {
        let e = send(head).await;
        // Where the server closes with part of a large head unread, the kernel may
        // reset the connection and the client lose the answer; closed it must be.
        let large = what != "1000 headers";
        assert!(
            e.status == Some(431) || (large && e.status.is_none()),
            "{what}: {}",
            e.text
        );
        assert!(e.after < Duration::from_secs(2), "{what}: {:?}", e.after);
    }
    let e = send(format!(
        "GET /healthz HTTP/1.1\r\nHost: a\r\nConnection: close\r\nX: {}\r\n\r\n",
        "a".repeat(60_000)
    ))
    .await;
    assert_eq!(e.status, Some(200), "{}", e.text);
}
