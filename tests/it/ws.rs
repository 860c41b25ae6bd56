//! Black-box tests of the streaming endpoint over the real binary: answers in order,
//! bad frames, limits (message size, frame rate), tokens, origins, session counts, idle
//! and non-reading clients, shutdown, and switching the estimator.

use crate::common::{
    ANSWER_WAIT as WAIT, TestServer, Ws, answer, fixed_calibration, fixed_calibration_as,
};
use futures_util::{SinkExt, StreamExt};
use serde_json::{Value, json};
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::{self, Message};

/// Opens a stream, trying again for a moment while the server is still closing the
/// session the caller just ended.
async fn connect_soon(server: &TestServer, id: &str) -> Ws {
    for _ in 0..50 {
        match connect_with(server, id, &[]).await {
            Ok(ws) => return ws,
            Err((503, _)) => tokio::time::sleep(Duration::from_millis(10)).await,
            Err(e) => panic!("stream refused: {e:?}"),
        }
    }
    panic!("the closed session's place was not freed within 0.5 s");
}

fn stream_path(id: &str) -> String {
    format!("/v1/calibrations/{id}/stream")
}

async fn connect(server: &TestServer, id: &str) -> Ws {
    connect_with(server, id, &[]).await.expect("stream opens")
}

/// Opens a stream with extra request headers; an HTTP refusal comes back as its status
/// and body.
async fn connect_with(
    server: &TestServer,
    id: &str,
    headers: &[(&str, &str)],
) -> Result<Ws, (u16, Value)> {
    let mut req = server
        .ws_url(&stream_path(id))
        .into_client_request()
        .unwrap();
    for (k, v) in headers {
        req.headers_mut().insert(
            tungstenite::http::HeaderName::from_bytes(k.as_bytes()).unwrap(),
            tungstenite::http::HeaderValue::from_str(v).unwrap(),
        );
    }
    match tokio_tungstenite::connect_async(req).await {
        Ok((ws, _)) => Ok(ws),
        Err(tungstenite::Error::Http(res)) => {
            let status = res.status().as_u16();
            let ct = res.headers()["content-type"].to_str().unwrap().to_string();
            assert_eq!(ct, "application/problem+json", "refusals are problem+json");
            let body = serde_json::from_slice(res.body().as_deref().unwrap_or(b"null")).unwrap();
            Err((status, body))
        }
        Err(e) => panic!("unexpected connect error: {e}"),
    }
}

/// Reads until the server's close frame; returns its code.
async fn close_code(ws: &mut Ws) -> u16 {
    loop {
        match tokio::time::timeout(WAIT, ws.next())
            .await
            .expect("a close frame in time")
        {
            Some(Ok(Message::Close(Some(f)))) => return u16::from(f.code),
            Some(Ok(Message::Close(None))) => panic!("close frame without a code"),
            Some(Ok(_)) => continue,
            Some(Err(e)) => panic!("connection failed before a close frame: {e}"),
            None => panic!("connection ended without a close frame"),
        }
    }
}

/// Closes from the client side with 1000 (normal).
async fn bye(ws: &mut Ws) {
    ws.close(Some(tungstenite::protocol::CloseFrame {
        code: tungstenite::protocol::frame::coding::CloseCode::Normal,
        reason: "".into(),
    }))
    .await
    .unwrap();
    while let Some(Ok(_)) = ws.next().await {}
}

fn frame(seq: u64, s: [f64; 5]) -> Message {
    Message::text(json!({ "seq": seq, "s": s, "t": seq * 10 }).to_string())
}

async fn sessions(server: &TestServer) -> Value {
    let res = server
        .admin(reqwest::Method::GET, "/v1/sessions")
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 200);
    res.json().await.unwrap()
}

/// Waits until a finished session of this calibration with this close code is listed.
async fn wait_recorded(server: &TestServer, calibration_id: &str, code: u16) -> Value {
    for _ in 0..100 {
        let s = sessions(server).await;
        if let Some(r) = s["recent"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["close_code"] == json!(code) && r["calibration_id"] == calibration_id)
        {
            return r.clone();
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    panic!("no session recorded with close code {code}");
}

#[tokio::test]
async fn frames_are_answered_in_order_with_angles_and_ratios() {
    let server = TestServer::start();
    let id = fixed_calibration(&server, 17.0).await.0;
    let mut ws = connect(&server, &id).await;
    // Pipelined: all frames out before any answer is read.
    for seq in 0..50u64 {
        let v = 10.0 + seq as f64;
        ws.send(frame(seq, [v, v * 0.8, v, v * 0.8, v]))
            .await
            .unwrap();
    }
    for seq in 0..50u64 {
        let a = answer(&mut ws).await;
        assert_eq!(a["seq"], json!(seq), "{a}");
        assert_eq!(a["t"], json!(seq * 10), "t is echoed");
        let angles = a["angles"].as_array().unwrap();
        assert_eq!(angles.len(), 5);
        assert!(
            angles.iter().all(|r| r.as_array().unwrap().len() == 3
                && r.as_array().unwrap().iter().all(Value::is_f64))
        );
        let ratios = a["ratios"].as_object().unwrap();
        let keys: Vec<&str> = ratios.keys().map(String::as_str).collect();
        assert_eq!(keys, ["lateral_contact", "standard", "tripod"]);
        let sum: f64 = ratios.values().map(|r| r.as_f64().unwrap()).sum();
        assert!((sum - 1.0).abs() < 1e-9, "ratios sum to 1: {a}");
    }
    // A repeated or backwards seq is answered too, with its own seq.
    ws.send(frame(3, [20.0; 5])).await.unwrap();
    assert_eq!(answer(&mut ws).await["seq"], json!(3));
    bye(&mut ws).await;
    let rec = wait_recorded(&server, &id, 1000).await;
    assert_eq!(rec["frames"], json!(51));
    assert_eq!(rec["errors"], json!(0));
    assert_eq!(rec["calibration_id"], json!(id));
}

#[tokio::test]
async fn bad_frames_get_error_frames_and_the_session_goes_on() {
    let server = TestServer::start();
    let id = fixed_calibration(&server, 17.0).await.0;
    let mut ws = connect(&server, &id).await;
    let cases: [(&str, Option<u64>, &str); 7] = [
        ("{not json", None, "bad frame"),
        (r#"{"seq": 1, "s": [1, 2, 3, 4]}"#, Some(1), "got 4"),
        (
            r#"{"seq": 2, "s": [1, 2, 3, 4, 5], "x": 0}"#,
            Some(2),
            "unknown field `x`",
        ),
        (
            r#"{"seq": 3, "s": [1e999, 2, 3, 4, 5]}"#,
            Some(3),
            "out of range",
        ),
        (
            r#"{"seq": 4, "s": [1, 2, 9000, 4, 5]}"#,
            Some(4),
            "sensor 3 is 9000",
        ),
        (r#"{"seq": 5}"#, Some(5), "needs \"s\""),
        (
            r#"{"type": "config", "estimator": "fastest"}"#,
            None,
            "unknown variant",
        ),
    ];
    for (text, seq, needle) in cases {
        ws.send(Message::text(text)).await.unwrap();
        let a = answer(&mut ws).await;
        assert_eq!(a["type"], json!("error"), "{text}: {a}");
        assert_eq!(a["code"], json!("invalid_input"), "{a}");
        assert_eq!(a.get("seq").and_then(Value::as_u64), seq, "{text}: {a}");
        let detail = a["detail"].as_str().unwrap();
        assert!(detail.contains(needle), "{text}: {detail}");
    }
    ws.send(Message::binary(vec![1u8, 2, 3])).await.unwrap();
    let a = answer(&mut ws).await;
    assert_eq!(a["type"], json!("error"));
    assert!(a["detail"].as_str().unwrap().contains("binary"), "{a}");
    ws.send(frame(6, [20.0; 5])).await.unwrap();
    let a = answer(&mut ws).await;
    assert_eq!(a["seq"], json!(6));
    assert!(a.get("angles").is_some(), "{a}");
    bye(&mut ws).await;
    let rec = wait_recorded(&server, &id, 1000).await;
    assert_eq!(
        (rec["frames"].clone(), rec["errors"].clone()),
        (json!(1), json!(8))
    );
}

#[tokio::test]
async fn config_message_switches_the_estimator() {
    let server = TestServer::start();
    let id = fixed_calibration(&server, 17.0).await.0;
    let mut ws = connect(&server, &id).await;
    let s = [30.0, 22.0, 28.0, 21.0, 31.0];
    let ratios = |a: &Value| -> Vec<f64> {
        a["ratios"]
            .as_object()
            .unwrap()
            .values()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    ws.send(frame(0, s)).await.unwrap();
    let likelihood = ratios(&answer(&mut ws).await);
    assert!(
        likelihood.iter().all(|r| *r > 0.0),
        "eq 2.16 weighs every motion: {likelihood:?}"
    );

    ws.send(Message::text(
        r#"{"type": "config", "estimator": "euclidean"}"#,
    ))
    .await
    .unwrap();
    assert_eq!(
        answer(&mut ws).await,
        json!({"type": "config", "estimator": "euclidean"})
    );
    ws.send(frame(1, s)).await.unwrap();
    let euclidean = ratios(&answer(&mut ws).await);
    assert_eq!(
        euclidean.iter().filter(|r| **r == 0.0).count(),
        1,
        "eqs 2.8-2.9 weigh only the two nearest of three motions: {euclidean:?}"
    );

    ws.send(Message::text(
        r#"{"type": "config", "estimator": "likelihood"}"#,
    ))
    .await
    .unwrap();
    answer(&mut ws).await;
    ws.send(frame(2, s)).await.unwrap();
    assert_eq!(ratios(&answer(&mut ws).await), likelihood);
}

#[tokio::test]
async fn a_message_over_64_kib_is_closed_with_1009() {
    let server = TestServer::start();
    let id = fixed_calibration(&server, 17.0).await.0;
    let mut ws = connect(&server, &id).await;
    let big = format!(
        r#"{{"seq": 1, "s": [1,2,3,4,5], "pad": "{}"}}"#,
        "x".repeat(65 * 1024)
    );
    ws.send(Message::text(big)).await.unwrap();
    assert_eq!(close_code(&mut ws).await, 1009);
    wait_recorded(&server, &id, 1009).await;
    // Just under the limit is a frame like any other (refused for its unknown field).
    let mut ws = connect(&server, &id).await;
    let fits = format!(r#"{{"seq": 1, "pad": "{}"}}"#, "x".repeat(60 * 1024));
    ws.send(Message::text(fits)).await.unwrap();
    assert_eq!(answer(&mut ws).await["type"], json!("error"));
}

#[tokio::test]
async fn unknown_calibration_is_404_before_upgrading() {
    let server = TestServer::start();
    let (status, body) = connect_with(&server, "no-such-id", &[])
        .await
        .err()
        .unwrap();
    assert_eq!(status, 404);
    assert_eq!(body["code"], json!("not_found"));
}

#[tokio::test]
async fn client_tokens_are_required_when_set() {
    let Some(server) = TestServer::start_local_only(
        "sets HANDFIT_CLIENT_TOKENS",
        &["--no-default-profiles"],
        &[("HANDFIT_CLIENT_TOKENS", "tok-a,tok-b")],
    ) else {
        return;
    };
    let id = fixed_calibration_as(&server, 17.0, "tok-b").await.0;
    let (status, body) = connect_with(&server, &id, &[]).await.err().unwrap();
    assert_eq!((status, body["code"].clone()), (401, json!("unauthorized")));
    let (status, body) = connect_with(&server, &id, &[("authorization", "Bearer wrong")])
        .await
        .err()
        .unwrap();
    assert_eq!((status, body["code"].clone()), (403, json!("forbidden")));

    let mut ws = connect_with(&server, &id, &[("authorization", "Bearer tok-b")])
        .await
        .unwrap();
    ws.send(frame(0, [20.0; 5])).await.unwrap();
    assert_eq!(answer(&mut ws).await["seq"], json!(0));

    // A browser passes the token in the query.
    let url = server.ws_url(&format!("{}?token=tok-b", stream_path(&id)));
    let (mut ws, _) = tokio_tungstenite::connect_async(url).await.unwrap();
    ws.send(frame(0, [20.0; 5])).await.unwrap();
    assert_eq!(answer(&mut ws).await["seq"], json!(0));
    // The other client's token is good, the calibration is not its to see: 404.
    let url = server.ws_url(&format!("{}?token=tok-a", stream_path(&id)));
    match tokio_tungstenite::connect_async(url).await {
        Err(tungstenite::Error::Http(res)) => assert_eq!(res.status(), 404),
        other => panic!("another client's stream opened: {:?}", other.map(|_| ())),
    }
    let url = server.ws_url(&format!("{}?token=nope", stream_path(&id)));
    match tokio_tungstenite::connect_async(url).await {
        Err(tungstenite::Error::Http(res)) => assert_eq!(res.status(), 403),
        other => panic!("wrong query token accepted: {:?}", other.map(|_| ())),
    }
}

#[tokio::test]
async fn browser_origins_must_be_allowed() {
    let Some(server) = TestServer::start_local_only(
        "sets --allowed-origins",
        &[
            "--no-default-profiles",
            "--allowed-origins",
            "https://panel.example",
        ],
        &[],
    ) else {
        return;
    };
    let id = fixed_calibration(&server, 17.0).await.0;
    let (status, body) = connect_with(&server, &id, &[("origin", "https://evil.example")])
        .await
        .err()
        .unwrap();
    assert_eq!((status, body["code"].clone()), (403, json!("forbidden")));
    assert!(body["detail"].as_str().unwrap().contains("evil.example"));
    connect_with(&server, &id, &[("origin", "https://panel.example")])
        .await
        .expect("an allowed origin");
    // The same origin written with its default port and in capitals is the same origin.
    connect_with(&server, &id, &[("origin", "https://Panel.Example:443")])
        .await
        .expect("an allowed origin, with its default port");
    let (status, _) = connect_with(&server, &id, &[("origin", "https://panel.example:8443")])
        .await
        .err()
        .unwrap();
    assert_eq!(status, 403, "another port is another origin");
    // The server's own origin (a page it served, like the admin panel) needs no listing.
    let host = server.url.trim_start_matches("http://").to_string();
    connect_with(&server, &id, &[("origin", &format!("http://{host}"))])
        .await
        .expect("the server's own origin");
    // No Origin header: not a browser, allowed.
    connect(&server, &id).await;
}

#[tokio::test]
async fn a_stream_ticket_opens_its_calibration_once() {
    let Some(server) = TestServer::start_local_only(
        "sets HANDFIT_CLIENT_TOKENS",
        &["--no-default-profiles"],
        &[("HANDFIT_CLIENT_TOKENS", "tok-a")],
    ) else {
        return;
    };
    let id = fixed_calibration_as(&server, 17.0, "tok-a").await.0;
    let other = fixed_calibration_as(&server, 17.0, "tok-a").await.0;
    let ticket_path = format!("/v1/calibrations/{id}/stream-tickets");
    // Asking for a ticket takes a client token in the header, like any client route.
    let resp = server.post(&ticket_path).send().await.unwrap();
    assert_eq!(resp.status(), 401);
    let resp = server
        .post(&ticket_path)
        .bearer_auth("tok-a")
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 201);
    let t: Value = resp.json().await.unwrap();
    assert_eq!(t["expires_in_s"], json!(60));
    let ticket = t["ticket"].as_str().unwrap().to_string();
    let url =
        |cal: &str, ticket: &str| server.ws_url(&format!("{}?ticket={ticket}", stream_path(cal)));
    // Not for another calibration.
    match tokio_tungstenite::connect_async(url(&other, &ticket)).await {
        Err(tungstenite::Error::Http(res)) => assert_eq!(res.status(), 403),
        other => panic!(
            "a ticket opened another calibration: {:?}",
            other.map(|_| ())
        ),
    }
    let (mut ws, _) = tokio_tungstenite::connect_async(url(&id, &ticket))
        .await
        .expect("the ticket opens its stream");
    ws.send(frame(0, [20.0; 5])).await.unwrap();
    assert_eq!(answer(&mut ws).await["seq"], json!(0));
    // Once only.
    match tokio_tungstenite::connect_async(url(&id, &ticket)).await {
        Err(tungstenite::Error::Http(res)) => assert_eq!(res.status(), 403),
        other => panic!("a ticket opened a stream twice: {:?}", other.map(|_| ())),
    }
    // A ticket for an unknown calibration is not issued.
    let resp = server
        .post("/v1/calibrations/nobody/stream-tickets")
        .bearer_auth("tok-a")
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 404);
}

#[tokio::test]
async fn more_sessions_than_the_maximum_get_503() {
    let Some(server) = TestServer::start_local_only(
        "sets --max-sessions and counts every live session",
        &["--no-default-profiles", "--max-sessions", "2"],
        &[],
    ) else {
        return;
    };
    let id = fixed_calibration(&server, 17.0).await.0;
    let mut a = connect(&server, &id).await;
    let _b = connect(&server, &id).await;
    let (status, body) = connect_with(&server, &id, &[]).await.err().unwrap();
    assert_eq!(
        (status, body["code"].clone()),
        (503, json!("too_many_sessions"))
    );
    assert_eq!(sessions(&server).await["live"].as_array().unwrap().len(), 2);
    bye(&mut a).await;
    // The place is freed as soon as the session has closed.
    let mut c = connect_soon(&server, &id).await;
    c.send(frame(0, [20.0; 5])).await.unwrap();
    assert_eq!(answer(&mut c).await["seq"], json!(0));
}

/// A WebSocket client over a bare TCP socket that never answers pings and can stop
/// reading: what the tungstenite client cannot be made to do.
struct RawWs {
    tcp: TcpStream,
}

impl RawWs {
    async fn connect(server: &TestServer, path: &str, recv_buffer: Option<u32>) -> RawWs {
        let addr: std::net::SocketAddr = server.url.trim_start_matches("http://").parse().unwrap();
        let sock = tokio::net::TcpSocket::new_v4().unwrap();
        if let Some(n) = recv_buffer {
            sock.set_recv_buffer_size(n).unwrap();
        }
        let mut tcp = sock.connect(addr).await.unwrap();
        let req = format!(
            "GET {path} HTTP/1.1\r\nHost: {addr}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
             Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
        );
        tcp.write_all(req.as_bytes()).await.unwrap();
        let mut head = Vec::new();
        while !head.ends_with(b"\r\n\r\n") {
            let mut b = [0u8; 1];
            tcp.read_exact(&mut b).await.unwrap();
            head.push(b[0]);
        }
        let head = String::from_utf8(head).unwrap();
        assert!(head.starts_with("HTTP/1.1 101"), "{head}");
        RawWs { tcp }
    }

    /// A masked text frame (the all-zero mask leaves the payload as it is).
    async fn send_text(&mut self, text: &str) -> std::io::Result<()> {
        let mut f = vec![0x81u8];
        let n = text.len();
        if n < 126 {
            f.push(0x80 | n as u8);
        } else {
            f.push(0x80 | 126);
            f.extend_from_slice(&(n as u16).to_be_bytes());
        }
        f.extend_from_slice(&[0, 0, 0, 0]);
        f.extend_from_slice(text.as_bytes());
        self.tcp.write_all(&f).await
    }

    /// The next frame from the server: opcode and payload.
    async fn read_frame(&mut self) -> (u8, Vec<u8>) {
        let mut h = [0u8; 2];
        self.tcp.read_exact(&mut h).await.unwrap();
        let mut n = (h[1] & 0x7f) as usize;
        if n == 126 {
            let mut b = [0u8; 2];
            self.tcp.read_exact(&mut b).await.unwrap();
            n = u16::from_be_bytes(b) as usize;
        } else if n == 127 {
            let mut b = [0u8; 8];
            self.tcp.read_exact(&mut b).await.unwrap();
            n = u64::from_be_bytes(b) as usize;
        }
        let mut p = vec![0u8; n];
        self.tcp.read_exact(&mut p).await.unwrap();
        (h[0] & 0x0f, p)
    }
}

#[tokio::test]
async fn a_silent_socket_is_pinged_then_closed() {
    let Some(server) = TestServer::start_local_only(
        "sets --ws-idle-timeout",
        &["--no-default-profiles", "--ws-idle-timeout", "400ms"],
        &[],
    ) else {
        return;
    };
    let id = fixed_calibration(&server, 17.0).await.0;
    let mut raw = RawWs::connect(&server, &stream_path(&id), None).await;
    let started = std::time::Instant::now();
    let (op, _) = tokio::time::timeout(WAIT, raw.read_frame()).await.unwrap();
    assert_eq!(op, 0x9, "a ping first");
    assert!(started.elapsed() >= Duration::from_millis(350));
    let (op, payload) = tokio::time::timeout(WAIT, raw.read_frame()).await.unwrap();
    assert_eq!(op, 0x8, "then a close frame");
    assert_eq!(u16::from_be_bytes([payload[0], payload[1]]), 1008);
    assert!(started.elapsed() >= Duration::from_millis(750));
    wait_recorded(&server, &id, 1008).await;

    // A client that answers pings (tungstenite does while reading) stays open.
    let mut ws = connect(&server, &id).await;
    let mut pings = 0;
    let _ = tokio::time::timeout(Duration::from_millis(2000), async {
        while let Some(m) = ws.next().await {
            match m.unwrap() {
                Message::Ping(_) => pings += 1,
                other => panic!("no close while pongs come back: {other:?}"),
            }
        }
        panic!("the stream ended while pongs came back");
    })
    .await;
    assert!(pings >= 2, "pinged every idle period: {pings}");
    ws.send(frame(0, [20.0; 5])).await.unwrap();
    assert_eq!(answer(&mut ws).await["seq"], json!(0));
}

#[tokio::test]
async fn a_client_that_stops_reading_is_closed_and_others_are_served() {
    let Some(server) = TestServer::start_local_only(
        "sets --ws-send-queue and waits for no session to be live",
        // The client sends as fast as it can until its answers back up, which takes as
        // many frames as the kernel's socket buffers hold (here under the default burst
        // of 1000, elsewhere maybe not): the frame rate is off, so that the send queue
        // is the only limit this client can meet.
        &[
            "--no-default-profiles",
            "--ws-send-queue",
            "8",
            "--ws-max-frame-rate",
            "0",
        ],
        &[],
    ) else {
        return;
    };
    let id = fixed_calibration(&server, 17.0).await.0;
    let mut raw = RawWs::connect(&server, &stream_path(&id), Some(4096)).await;
    let text = json!({ "seq": 0, "s": [20.0, 20.0, 20.0, 20.0, 20.0] }).to_string();
    // Send and never read, until the server gives up on this client.
    let outcome = tokio::time::timeout(Duration::from_secs(60), async {
        let mut n = 0u64;
        loop {
            if raw.send_text(&text).await.is_err() {
                return n;
            }
            n += 1;
            if n.is_multiple_of(256) {
                let live = sessions(&server).await["live"].as_array().unwrap().len();
                if live == 0 {
                    return n;
                }
            }
        }
    })
    .await
    .expect("the non-reading client is closed");
    assert!(outcome > 8);
    let rec = wait_recorded(&server, &id, 1008).await;
    assert!(rec["frames"].as_u64().unwrap() > 8, "{rec}");
    // The server is unharmed.
    let mut ws = connect(&server, &id).await;
    ws.send(frame(0, [20.0; 5])).await.unwrap();
    assert_eq!(answer(&mut ws).await["seq"], json!(0));
}

#[tokio::test]
async fn sigterm_closes_live_sessions_with_1001_and_records_them() {
    let Some(mut server) = TestServer::start_local_only(
        "stops the server with SIGTERM and starts it again",
        &["--no-default-profiles"],
        &[],
    ) else {
        return;
    };
    let id = fixed_calibration(&server, 17.0).await.0;
    let mut ws = connect(&server, &id).await;
    for seq in 0..3 {
        ws.send(frame(seq, [20.0; 5])).await.unwrap();
        assert_eq!(answer(&mut ws).await["seq"], json!(seq));
    }
    let reader = tokio::spawn(async move { close_code(&mut ws).await });
    let status = tokio::task::spawn_blocking(move || {
        let status = server.terminate();
        (server, status)
    })
    .await
    .unwrap();
    let (mut server, status) = status;
    assert!(status.unwrap().success(), "clean exit on SIGTERM");
    assert_eq!(reader.await.unwrap(), 1001);
    server.restart();
    let rec = wait_recorded(&server, &id, 1001).await;
    assert_eq!(rec["frames"], json!(3));
    assert_eq!(rec["calibration_id"], json!(id));
}

#[tokio::test]
async fn a_dropped_connection_is_recorded_as_1006() {
    let server = TestServer::start();
    let id = fixed_calibration(&server, 17.0).await.0;
    let mut ws = connect(&server, &id).await;
    ws.send(frame(1, [20.0; 5])).await.unwrap();
    assert_eq!(answer(&mut ws).await["seq"], json!(1));
    // Gone without a closing handshake: the TCP connection just ends.
    drop(ws);
    let rec = wait_recorded(&server, &id, 1006).await;
    assert_eq!(rec["frames"], json!(1));
}

#[tokio::test]
async fn a_client_past_the_frame_rate_is_closed_with_4029() {
    // A burst of 5, then one message per 1000 s: nothing comes back while the test runs.
    let Some(server) = TestServer::start_local_only(
        "sets --ws-max-frame-rate and --ws-frame-burst",
        &[
            "--no-default-profiles",
            "--ws-max-frame-rate",
            "0.001",
            "--ws-frame-burst",
            "5",
        ],
        &[],
    ) else {
        return;
    };
    let id = fixed_calibration(&server, 17.0).await.0;
    // Within the burst (a config counts like a frame): every message answered, and the
    // session ends when the client closes it.
    let mut ws = connect(&server, &id).await;
    ws.send(Message::text(
        json!({"type": "config", "estimator": "euclidean"}).to_string(),
    ))
    .await
    .unwrap();
    assert_eq!(answer(&mut ws).await["type"], json!("config"));
    for seq in 0..4 {
        ws.send(frame(seq, [20.0; 5])).await.unwrap();
        assert_eq!(answer(&mut ws).await["seq"], json!(seq));
    }
    bye(&mut ws).await;
    wait_recorded(&server, &id, 1000).await;

    // A new session has its own burst; one message past it, sent without waiting, and
    // the session is closed with 4029 after the answers to the five before it.
    let mut ws = connect(&server, &id).await;
    for seq in 0..6 {
        ws.send(frame(seq, [20.0; 5])).await.unwrap();
    }
    for seq in 0..5 {
        assert_eq!(answer(&mut ws).await["seq"], json!(seq));
    }
    let close = match tokio::time::timeout(WAIT, ws.next())
        .await
        .expect("a close frame in time")
    {
        Some(Ok(Message::Close(Some(f)))) => f,
        other => panic!("expected the close frame, got {other:?}"),
    };
    assert_eq!(u16::from(close.code), 4029);
    assert_eq!(
        close.reason.as_str(),
        "frame rate over 0.001 per second (burst 5)"
    );
    let rec = wait_recorded(&server, &id, 4029).await;
    assert_eq!(rec["frames"], json!(5));
}
