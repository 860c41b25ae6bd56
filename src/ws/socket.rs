//! The upgrade handler and the socket loop: checks before upgrading, then one task per
//! session that reads a frame, takes it from the stream's allowance of messages
//! ([`crate::service::limits::FrameRate`]), answers it inline through [`Session`],
//! pings a silent client, closes on shutdown, and records the session when it ends.
//! Close codes are listed in the [module header](super).
use super::machine::{Outcome, Session};
use crate::config::Origin;
use crate::problem::Problem;
use crate::service::ServiceError;
use crate::service::auth::Presented;
use crate::service::calibrations::PreparedCalibration;
use crate::service::sessions::{CLOSE_ERASED, Slot};
use crate::state::AppState;
use axum::extract::ws::{
    CloseFrame, Message, WebSocket, WebSocketUpgrade, close_code,
    rejection::WebSocketUpgradeRejection,
};
use axum::extract::{Path, State};
use axum::http::{HeaderMap, Uri, header};
use axum::response::{IntoResponse, Response};
use futures_util::{Sink, SinkExt, Stream};
use std::borrow::Cow;
use std::collections::VecDeque;
use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::task::Poll;
use std::time::Duration;
use tokio::time::Instant;
use tokio_tungstenite::tungstenite;

/// Read buffer per connection. Frames are under 100 bytes, so 4 KiB reads many at once,
/// where tungstenite's 128 KiB default would make each idle session cost ~130 KiB.
const READ_BUFFER: usize = 4 * 1024;
/// Bound on tungstenite's own write buffer; the session's queue is the real bound, this
/// only guards against a frame piling up behind one that would not go out.
const MAX_WRITE_BUFFER: usize = 256 * 1024;
/// How long a closing session waits for its close frame to go out and be answered.
const CLOSE_GRACE: Duration = Duration::from_secs(2);

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct StreamQuery {
    /// A client token, for clients that cannot set `Authorization` (prefer a ticket:
    /// a token in a URL ends up in logs).
    token: Option<String>,
    /// A stream ticket from `POST /v1/calibrations/{id}/stream-tickets`.
    ticket: Option<String>,
}

/// `GET /v1/calibrations/{id}/stream`.
pub async fn upgrade(
    State(state): State<AppState>,
    Path(id): Path<String>,
    uri: Uri,
    headers: HeaderMap,
    ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Response {
    match admit(&state, &id, &uri, &headers).await {
        Ok((calibration, slot)) => match ws {
            Ok(ws) => ws
                .read_buffer_size(READ_BUFFER)
                .write_buffer_size(0)
                .max_write_buffer_size(MAX_WRITE_BUFFER)
                .max_message_size(state.config.ws_max_message)
                .max_frame_size(state.config.ws_max_message)
                .on_upgrade(move |socket| run(socket, state, calibration, slot)),
            Err(rejection) => Problem::invalid_input(format!(
                "this route needs a WebSocket upgrade request: {rejection}"
            ))
            .into_response(),
        },
        Err(e) => e.into_response(),
    }
}

/// Every check that can refuse the session, in order, before upgrading (the module
/// header lists them).
async fn admit(
    state: &AppState,
    id: &str,
    uri: &Uri,
    headers: &HeaderMap,
) -> Result<(Arc<PreparedCalibration>, Slot), Problem> {
    let query = axum::extract::Query::<StreamQuery>::try_from_uri(uri)
        .map_err(|e| Problem::invalid_input(format!("query: {}", e.body_text())))?;
    let service = &state.service;
    let principal = match &query.ticket {
        Some(ticket) => service.redeem_ticket(id, ticket).await,
        None => {
            let presented = match Presented::from_authorization(
                headers.get(header::AUTHORIZATION).map(|v| v.as_bytes()),
            ) {
                Presented::Missing => match query.token.as_deref().filter(|t| !t.is_empty()) {
                    Some(t) => Presented::Token(t),
                    None => Presented::Missing,
                },
                other => other,
            };
            service.access.client(presented).await
        }
    };
    let principal = principal.map_err(|e| e.problem())?;
    if let Some(origin) = headers.get(header::ORIGIN) {
        let given = origin.to_str().ok().and_then(|o| Origin::parse(o).ok());
        let host = headers.get(header::HOST).and_then(|h| h.to_str().ok());
        // The server's own pages (the admin panel) are same-origin: always allowed.
        let allowed = given.is_some_and(|o| {
            host.is_some_and(|h| o.is_host(h)) || state.config.allowed_origins.contains(&o)
        });
        if !allowed {
            return Err(ServiceError::Forbidden(format!(
                "origin {:?} is not in the allowed origins",
                crate::problem::echo(&String::from_utf8_lossy(origin.as_bytes()))
            ))
            .problem());
        }
    }
    service
        .admit_stream(id, &principal)
        .await
        .map_err(|e| e.problem())
}

/// How a session ended: the close code to record and, when the server closes, the
/// close frame to send.
enum End {
    /// The client sent a close frame (its code, or 1005 when it gave none).
    ByClient(u16),
    /// The connection went away without a close frame.
    Dropped,
    /// The server closes with this code and reason; `handshake`: wait for the client's
    /// answering close frame (when the client can still be expected to read).
    ByServer {
        code: u16,
        reason: Cow<'static, str>,
        handshake: bool,
    },
}

enum Event {
    Incoming(Message),
    ReadFailed(axum::Error),
    Eof,
    WriteFailed(axum::Error),
    Shutdown,
    /// Asked to close: its credential revoked, its calibration erased.
    Ended(u16),
    Timer,
}

async fn run(
    mut socket: WebSocket,
    state: AppState,
    calibration: Arc<PreparedCalibration>,
    slot: Slot,
) {
    state.metrics.session_opened();
    let mut session = Session::new(calibration);
    let mut queue = VecDeque::new();
    let end = drive(&mut socket, &mut session, &mut queue, &state, &slot).await;
    let close_code = close(&mut socket, &mut queue, end).await;
    drop(socket);
    let record = slot.record(close_code);
    tracing::info!(
        session = %record.id,
        calibration = %record.calibration_id,
        frames = record.frames,
        errors = record.errors,
        out_of_order = session.out_of_order(),
        close_code,
        "stream session ended"
    );
    // Queued (never waited for) before the place is freed, so a shutdown that waits
    // for every place finds every record queued; the recorder writes it after, off
    // the path of the next client's admission.
    state.service.recorder.record(record);
    drop(slot);
    state.metrics.session_closed();
}

/// Ends the WebSocket as `end` says; returns the close code to record.
async fn close(socket: &mut WebSocket, queue: &mut VecDeque<Message>, end: End) -> u16 {
    match end {
        End::ByClient(code) => {
            // tungstenite has queued the answering close frame; send it.
            let _ = tokio::time::timeout(CLOSE_GRACE, socket.flush()).await;
            code
        }
        End::Dropped => close_code::ABNORMAL,
        End::ByServer {
            code,
            reason,
            handshake,
        } => {
            let _ = tokio::time::timeout(CLOSE_GRACE, async {
                for m in queue.drain(..) {
                    socket.feed(m).await?;
                }
                socket
                    .send(Message::Close(Some(CloseFrame {
                        code,
                        reason: String::from(reason).into(),
                    })))
                    .await?;
                if handshake {
                    // Read until the client's answering close (or the connection ends).
                    while let Some(Ok(_)) = futures_util::StreamExt::next(&mut *socket).await {}
                }
                Ok::<(), axum::Error>(())
            })
            .await;
            code
        }
    }
}

/// The session loop: one event at a time, writes driven alongside reads.
async fn drive(
    socket: &mut WebSocket,
    session: &mut Session,
    queue: &mut VecDeque<Message>,
    state: &AppState,
    slot: &Slot,
) -> End {
    let idle = state.config.ws_idle_timeout;
    let send_queue = state.config.ws_send_queue.max(1);
    let mut last_seen = Instant::now();
    let mut pinged = false;
    let timer = tokio::time::sleep_until(last_seen + idle);
    tokio::pin!(timer);
    let shutdown = slot.shutdown_token().cancelled();
    tokio::pin!(shutdown);
    let ending = slot.ending.clone();
    let ended = ending.ended();
    tokio::pin!(ended);
    let mut unflushed = false;
    let frame_rate = state.service.limits.stream();

    loop {
        let event = std::future::poll_fn(|cx| {
            // Hand queued answers to the socket as far as it takes them.
            while !queue.is_empty() {
                match Pin::new(&mut *socket).poll_ready(cx) {
                    Poll::Ready(Ok(())) => {
                        let m = queue.pop_front().expect("queue is not empty");
                        if let Err(e) = Pin::new(&mut *socket).start_send(m) {
                            return Poll::Ready(Event::WriteFailed(e));
                        }
                        unflushed = true;
                    }
                    Poll::Ready(Err(e)) => return Poll::Ready(Event::WriteFailed(e)),
                    Poll::Pending => break,
                }
            }
            if unflushed {
                match Pin::new(&mut *socket).poll_flush(cx) {
                    Poll::Ready(Ok(())) => unflushed = false,
                    Poll::Ready(Err(e)) => return Poll::Ready(Event::WriteFailed(e)),
                    Poll::Pending => {}
                }
            }
            if shutdown.as_mut().poll(cx).is_ready() {
                return Poll::Ready(Event::Shutdown);
            }
            if let Poll::Ready(code) = ended.as_mut().poll(cx) {
                return Poll::Ready(Event::Ended(code));
            }
            if timer.as_mut().poll(cx).is_ready() {
                return Poll::Ready(Event::Timer);
            }
            match Pin::new(&mut *socket).poll_next(cx) {
                Poll::Ready(Some(Ok(m))) => Poll::Ready(Event::Incoming(m)),
                Poll::Ready(Some(Err(e))) => Poll::Ready(Event::ReadFailed(e)),
                Poll::Ready(None) => Poll::Ready(Event::Eof),
                Poll::Pending => Poll::Pending,
            }
        })
        .await;

        match event {
            Event::Incoming(m) => {
                last_seen = Instant::now();
                pinged = false;
                // Every message that asks for work counts, a refused one too; the
                // answers of those before it still go out before the close.
                let asks = matches!(m, Message::Text(_) | Message::Binary(_));
                if asks
                    && let Some(rate) = &frame_rate
                    && !rate.admit()
                {
                    return End::ByServer {
                        code: super::CLOSE_FRAME_RATE,
                        reason: rate.close_reason().into(),
                        handshake: false,
                    };
                }
                let outcome = match m {
                    Message::Text(text) => session.on_text(text.as_str()),
                    Message::Binary(_) => session.on_binary(),
                    Message::Ping(_) | Message::Pong(_) => continue,
                    Message::Close(frame) => {
                        return End::ByClient(frame.map_or(close_code::STATUS, |f| f.code));
                    }
                };
                match outcome {
                    Outcome::Estimated => {
                        slot.counters.frames.fetch_add(1, Ordering::Relaxed);
                        state.metrics.frame_estimated(last_seen.elapsed());
                    }
                    Outcome::Refused(code) => {
                        slot.counters.errors.fetch_add(1, Ordering::Relaxed);
                        state.metrics.error(code);
                    }
                    Outcome::Configured => {}
                }
                if queue.len() >= send_queue {
                    queue.clear();
                    return End::ByServer {
                        code: close_code::POLICY,
                        reason: "not reading: too many answers waiting".into(),
                        handshake: false,
                    };
                }
                queue.push_back(Message::Text(session.output().into()));
            }
            Event::Timer => {
                let now = Instant::now();
                if now >= last_seen + idle * 2 {
                    return End::ByServer {
                        code: close_code::POLICY,
                        reason: "idle: no message or pong in time".into(),
                        handshake: false,
                    };
                }
                if now >= last_seen + idle && !pinged {
                    pinged = true;
                    queue.push_back(Message::Ping(Default::default()));
                    timer.as_mut().reset(last_seen + idle * 2);
                } else if pinged {
                    timer.as_mut().reset(last_seen + idle * 2);
                } else {
                    timer.as_mut().reset(last_seen + idle);
                }
            }
            Event::Ended(code) => {
                return End::ByServer {
                    code,
                    reason: if code == CLOSE_ERASED {
                        "the calibration was erased"
                    } else {
                        "the credential was revoked"
                    }
                    .into(),
                    handshake: true,
                };
            }
            Event::Shutdown => {
                // Frames that have already arrived are answered before the close, so a
                // client reconnecting elsewhere loses only what was still on the wire.
                answer_arrived(socket, session, queue, state, slot);
                return End::ByServer {
                    code: close_code::AWAY,
                    reason: "server shutting down".into(),
                    handshake: true,
                };
            }
            Event::ReadFailed(e) => return classify_read_error(e),
            Event::Eof => return End::Dropped,
            Event::WriteFailed(e) => {
                tracing::debug!(error = %e, "stream session: write failed");
                return End::Dropped;
            }
        }
    }
}

/// Most frames answered at shutdown without waiting for more.
const ANSWER_AT_SHUTDOWN: usize = 1024;

/// Answers the text frames the socket already holds (read, or buffered), without
/// waiting for any that have not arrived, into `queue`.
fn answer_arrived(
    socket: &mut WebSocket,
    session: &mut Session,
    queue: &mut VecDeque<Message>,
    state: &AppState,
    slot: &Slot,
) {
    use futures_util::{FutureExt, StreamExt};
    for _ in 0..ANSWER_AT_SHUTDOWN {
        let Some(Some(Ok(Message::Text(text)))) = socket.next().now_or_never() else {
            break;
        };
        match session.on_text(text.as_str()) {
            Outcome::Estimated => {
                slot.counters.frames.fetch_add(1, Ordering::Relaxed);
            }
            Outcome::Refused(code) => {
                slot.counters.errors.fetch_add(1, Ordering::Relaxed);
                state.metrics.error(code);
            }
            Outcome::Configured => {}
        }
        queue.push_back(Message::Text(session.output().into()));
    }
}

fn classify_read_error(e: axum::Error) -> End {
    let inner = e.into_inner();
    match inner.downcast_ref::<tungstenite::Error>() {
        Some(tungstenite::Error::Capacity(_)) => End::ByServer {
            code: close_code::SIZE,
            reason: "message too big".into(),
            handshake: false,
        },
        // The peer went away without a closing handshake: dropped, not a protocol fault.
        Some(tungstenite::Error::Protocol(
            tungstenite::error::ProtocolError::ResetWithoutClosingHandshake,
        )) => End::Dropped,
        Some(tungstenite::Error::Protocol(_)) => End::ByServer {
            code: close_code::PROTOCOL,
            reason: "WebSocket protocol error".into(),
            handshake: false,
        },
        Some(tungstenite::Error::Utf8(_)) => End::ByServer {
            code: close_code::INVALID,
            reason: "text frame is not UTF-8".into(),
            handshake: false,
        },
        _ => End::Dropped,
    }
}

#[cfg(test)]
mod tests {
    use crate::estimation::{fit_base_person, fixed_model};
    use crate::sim::{CANDIDATE_2, SimPerson};
    use crate::store::{CalibrationMode, NewCalibration};
    use futures_util::{SinkExt, StreamExt};
    use tokio_tungstenite::tungstenite::protocol::CloseFrame;
    use tokio_tungstenite::tungstenite::protocol::frame::Frame;
    use tokio_tungstenite::tungstenite::protocol::frame::coding::{CloseCode, Data, OpCode};
    use tokio_tungstenite::tungstenite::{Bytes, Message};

    /// A server on a free port with one calibration; its state, stream URL and stopper.
    async fn server() -> (
        crate::state::AppState,
        String,
        tokio::sync::oneshot::Sender<()>,
        tempfile::TempDir,
    ) {
        let (state, dir) = crate::state::AppState::scratch().await;
        let store = &state.service.store;
        let rec = SimPerson::new(18.0, 3).recording("base", &CANDIDATE_2, 6, 3);
        let (bp, _) = fit_base_person(&rec).unwrap();
        let fist: Vec<_> = SimPerson::new(18.0, 4)
            .fist(5, 4)
            .iter()
            .map(|f| f.s)
            .collect();
        let model = fixed_model(std::slice::from_ref(&bp), 0, None, &fist).unwrap();
        let audit = crate::store::Audit::new(&Default::default(), "test", None);
        let row = store
            .insert_base_person(bp, None, &audit, None)
            .await
            .unwrap();
        let cal = store
            .insert_calibration(
                NewCalibration {
                    user: "u".into(),
                    mode: CalibrationMode::Fixed(row.id),
                    base_persons: Vec::new(),
                    model,
                    normalization: None,
                    owner: None,
                },
                &audit,
                None,
            )
            .await
            .unwrap();
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        tokio::spawn(crate::app::run(state.clone(), listener, async {
            let _ = stopped.await;
        }));
        let url = format!("ws://{addr}/v1/calibrations/{}/stream", cal.id);
        (state, url, stop, dir)
    }

    /// Sends `m`, then returns the close frame the server answers with.
    async fn close_answer(url: &str, m: Message) -> Option<CloseFrame> {
        let (mut ws, _) = tokio_tungstenite::connect_async(url).await.unwrap();
        ws.send(m).await.unwrap();
        loop {
            match tokio::time::timeout(std::time::Duration::from_secs(5), ws.next())
                .await
                .expect("an answer in time")
            {
                Some(Ok(Message::Close(frame))) => return frame,
                Some(Ok(_)) => continue,
                other => panic!("no close frame: {other:?}"),
            }
        }
    }

    /// Waits until as many sessions as `expected` are recorded, then checks their close
    /// codes (in any order: sessions ending in the same millisecond may list either way).
    async fn assert_recorded(state: &crate::state::AppState, expected: &[u16]) {
        let mut expected: Vec<Option<u16>> = expected.iter().map(|c| Some(*c)).collect();
        expected.sort();
        for _ in 0..100 {
            let recent = state.service.store.recent_sessions(100).await.unwrap();
            if recent.len() >= expected.len() {
                let mut codes: Vec<_> = recent.iter().map(|r| r.close_code).collect();
                codes.sort();
                assert_eq!(codes, expected);
                return;
            }
            tokio::time::sleep(std::time::Duration::from_millis(20)).await;
        }
        panic!("fewer than {} sessions recorded", expected.len());
    }

    #[tokio::test]
    async fn close_codes_are_the_documented_ones() {
        let (state, url, stop, _dir) = server().await;

        // The client's own code is echoed and recorded.
        let frame = close_answer(
            &url,
            Message::Close(Some(CloseFrame {
                code: CloseCode::from(4001),
                reason: "done".into(),
            })),
        )
        .await
        .expect("a code");
        assert_eq!(u16::from(frame.code), 4001);
        assert_recorded(&state, &[4001]).await;

        // No code: answered without one, recorded as 1005.
        assert!(close_answer(&url, Message::Close(None)).await.is_none());
        assert_recorded(&state, &[4001, 1005]).await;

        // A code a close frame may not carry: 1002.
        let frame = close_answer(
            &url,
            Message::Close(Some(CloseFrame {
                code: CloseCode::from(1006),
                reason: "".into(),
            })),
        )
        .await
        .expect("a code");
        assert_eq!(u16::from(frame.code), 1002);
        assert_recorded(&state, &[4001, 1005, 1002]).await;

        // A text message that is not UTF-8: 1007.
        let bad = Frame::message(
            Bytes::from_static(&[b'{', 0xff, 0xfe, b'}']),
            OpCode::Data(Data::Text),
            true,
        );
        let frame = close_answer(&url, Message::Frame(bad))
            .await
            .expect("a code");
        assert_eq!(u16::from(frame.code), 1007);
        assert_recorded(&state, &[4001, 1005, 1002, 1007]).await;

        let _ = stop.send(());
    }
}
