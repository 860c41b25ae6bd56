//! The client side of the tools (`handfit replay`, `load`, `soak`), apart from the
//! server: URLs, connecting a stream, reading its answers and close frames, the REST
//! calls the tools make (calibrations, principals, user erasure, metrics), and
//! reopening a stream that dropped ([`reconnect`]). Built with the `tools` feature.
pub mod reconnect;

use crate::estimation::Sensors;
use crate::store::CalibrationMode;
use serde::Deserialize;
use std::borrow::Cow;
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::protocol::WebSocketConfig;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};

pub type ClientStream = WebSocketStream<MaybeTlsStream<TcpStream>>;

/// Errors of the client tools, with what was being done.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    #[error("bad URL {0:?}: give http://HOST:PORT or ws://HOST:PORT")]
    BadUrl(String),
    #[error("cannot open the stream {url}")]
    Connect {
        url: String,
        #[source]
        source: Box<tokio_tungstenite::tungstenite::Error>,
    },
    #[error("{what}: {source}")]
    Http {
        what: String,
        #[source]
        source: reqwest::Error,
    },
    /// An error answer to a request; `problem` as [`problem_text`] puts it.
    #[error("{what}: the server answered {status} {problem}")]
    Status {
        what: String,
        status: u16,
        problem: String,
    },
    /// An error answer to the upgrade (401, 403, 404: no such calibration, 503), before
    /// any frame was sent; `problem` as [`problem_text`] puts it.
    #[error("the server refused the stream {url}: {status} {problem}")]
    Refused {
        url: String,
        status: u16,
        problem: String,
    },
    #[error("{0}")]
    Other(String),
}

impl ClientError {
    /// The HTTP status of an error answer (to a request or to a stream's upgrade).
    pub fn status(&self) -> Option<u16> {
        match self {
            ClientError::Status { status, .. } | ClientError::Refused { status, .. } => {
                Some(*status)
            }
            _ => None,
        }
    }
}

/// The server's base as `http://HOST:PORT` and `ws://HOST:PORT`, from either form.
#[derive(Debug, Clone)]
pub struct Endpoint {
    pub http: String,
    pub ws: String,
    /// A client token, sent as `Authorization: Bearer` on every request.
    pub token: Option<String>,
}

impl Endpoint {
    pub fn parse(url: &str, token: Option<String>) -> Result<Endpoint, ClientError> {
        let url = url.trim_end_matches('/');
        let (http, ws) = if let Some(rest) = url.strip_prefix("http://") {
            (url.to_string(), format!("ws://{rest}"))
        } else if let Some(rest) = url.strip_prefix("ws://") {
            (format!("http://{rest}"), url.to_string())
        } else if let Some(rest) = url.strip_prefix("https://") {
            (url.to_string(), format!("wss://{rest}"))
        } else if let Some(rest) = url.strip_prefix("wss://") {
            (format!("https://{rest}"), url.to_string())
        } else {
            return Err(ClientError::BadUrl(url.to_string()));
        };
        if http.len() <= "https://".len() {
            return Err(ClientError::BadUrl(url.to_string()));
        }
        Ok(Endpoint { http, ws, token })
    }

    pub fn stream_url(&self, calibration: &str) -> String {
        format!(
            "{}{}",
            self.ws,
            crate::ws::STREAM_PATH.replace("{id}", calibration)
        )
    }

    /// Opens a stream with small buffers and Nagle off (frames are tiny and latency counts).
    pub async fn connect(&self, calibration: &str) -> Result<ClientStream, ClientError> {
        let url = self.stream_url(calibration);
        let connect_err = |e| ClientError::Connect {
            url: url.clone(),
            source: Box::new(e),
        };
        let mut req = url.as_str().into_client_request().map_err(connect_err)?;
        if let Some(t) = &self.token {
            let v = format!("Bearer {t}")
                .parse()
                .map_err(|_| ClientError::Other("the token is not a valid header value".into()))?;
            req.headers_mut().insert("authorization", v);
        }
        let config = WebSocketConfig::default()
            .read_buffer_size(16 * 1024)
            .write_buffer_size(0);
        let (ws, _) = tokio_tungstenite::connect_async_with_config(req, Some(config), true)
            .await
            .map_err(|e| match e {
                tokio_tungstenite::tungstenite::Error::Http(resp) => {
                    let status = resp.status().as_u16();
                    ClientError::Refused {
                        url: url.clone(),
                        status,
                        problem: problem_text(status, resp.body().as_deref().unwrap_or(&[])),
                    }
                }
                e => connect_err(e),
            })?;
        Ok(ws)
    }

    fn request(
        &self,
        client: &reqwest::Client,
        method: reqwest::Method,
        path: &str,
    ) -> reqwest::RequestBuilder {
        let r = client.request(method, format!("{}{path}", self.http));
        match &self.token {
            Some(t) => r.bearer_auth(t),
            None => r,
        }
    }

    /// Sends a request and reads its whole answer; an answer that is not a success is
    /// an error that says `what` was being done and what the server said.
    async fn call(
        &self,
        what: &str,
        request: reqwest::RequestBuilder,
    ) -> Result<String, ClientError> {
        let http = |source| ClientError::Http {
            what: what.to_string(),
            source,
        };
        let res = request.send().await.map_err(http)?;
        let status = res.status();
        let text = res.text().await.map_err(http)?;
        if !status.is_success() {
            return Err(ClientError::Status {
                what: what.to_string(),
                status: status.as_u16(),
                problem: problem_text(status.as_u16(), text.as_bytes()),
            });
        }
        Ok(text)
    }

    /// `POST /v1/calibrations`; returns the new calibration's id.
    pub async fn create_calibration(
        &self,
        client: &reqwest::Client,
        body: &serde_json::Value,
    ) -> Result<CreatedCalibration, ClientError> {
        let what = "creating a calibration (POST /v1/calibrations)";
        let request = self
            .request(client, reqwest::Method::POST, "/v1/calibrations")
            .json(body);
        let text = self.call(what, request).await?;
        serde_json::from_str(&text)
            .map_err(|e| ClientError::Other(format!("{what}: unexpected answer: {e}")))
    }

    /// `GET path`'s JSON answer; `what` says what was being done, in errors.
    pub async fn get_json(
        &self,
        client: &reqwest::Client,
        path: &str,
        what: &str,
    ) -> Result<serde_json::Value, ClientError> {
        let request = self.request(client, reqwest::Method::GET, path);
        let text = self.call(what, request).await?;
        serde_json::from_str(&text)
            .map_err(|e| ClientError::Other(format!("{what}: unexpected answer: {e}")))
    }

    /// `method path` with an optional JSON body; the answer's JSON, `Null` for an empty
    /// answer (204). `what` says what was being done, in errors.
    pub async fn send_json(
        &self,
        client: &reqwest::Client,
        method: reqwest::Method,
        path: &str,
        body: Option<&serde_json::Value>,
        what: &str,
    ) -> Result<serde_json::Value, ClientError> {
        let mut request = self.request(client, method, path);
        if let Some(body) = body {
            request = request.json(body);
        }
        let text = self.call(what, request).await?;
        if text.trim().is_empty() {
            return Ok(serde_json::Value::Null);
        }
        serde_json::from_str(&text)
            .map_err(|e| ClientError::Other(format!("{what}: unexpected answer: {e}")))
    }

    /// `POST /v1/calibrations/{id}/enrollment`: the calibration as it is after.
    pub async fn enroll_calibration(
        &self,
        client: &reqwest::Client,
        id: &str,
        body: &serde_json::Value,
    ) -> Result<serde_json::Value, ClientError> {
        let what = format!("enrolling calibration {id} (POST /v1/calibrations/{id}/enrollment)");
        let path = format!("/v1/calibrations/{id}/enrollment");
        let request = self
            .request(client, reqwest::Method::POST, &path)
            .json(body);
        let text = self.call(&what, request).await?;
        serde_json::from_str(&text)
            .map_err(|e| ClientError::Other(format!("{what}: unexpected answer: {e}")))
    }

    /// `DELETE /v1/calibrations/{id}`: the tools remove what they created.
    pub async fn delete_calibration(
        &self,
        client: &reqwest::Client,
        id: &str,
    ) -> Result<(), ClientError> {
        let path = format!("/v1/calibrations/{id}");
        let request = self.request(client, reqwest::Method::DELETE, &path);
        self.call(&format!("deleting calibration {id}"), request)
            .await
            .map(drop)
    }

    /// `process_resident_memory_bytes` and `handfit_sessions_open` from `GET /metrics`.
    pub async fn server_memory(
        &self,
        client: &reqwest::Client,
    ) -> Result<(f64, Option<f64>), ClientError> {
        let what = "reading GET /metrics";
        let request = self.request(client, reqwest::Method::GET, "/metrics");
        let text = self.call(what, request).await?;
        let rss = metric(&text, "process_resident_memory_bytes").ok_or_else(|| {
            ClientError::Other(format!(
                "{what}: no process_resident_memory_bytes in the answer"
            ))
        })?;
        Ok((rss, metric(&text, "handfit_sessions_open")))
    }
}

/// Longest piece of an error answer that is not a problem, repeated in a message.
const ANSWER_SHOWN: usize = 200;

/// The body of an error answer for people: `not_found: no calibration "x"` from the
/// server's problem+json (its `code` and `detail`), else the body as it came (cut to
/// `ANSWER_SHOWN` characters), else the status's reason (`Not Found`).
pub fn problem_text(status: u16, body: &[u8]) -> String {
    #[derive(Deserialize)]
    struct Problem {
        code: String,
        detail: String,
    }
    if let Ok(p) = serde_json::from_slice::<Problem>(body) {
        return format!("{}: {}", p.code, p.detail);
    }
    let text = String::from_utf8_lossy(body);
    let text = text.trim();
    match text.char_indices().nth(ANSWER_SHOWN) {
        _ if text.is_empty() => reqwest::StatusCode::from_u16(status)
            .ok()
            .and_then(|s| s.canonical_reason())
            .unwrap_or_default()
            .to_string(),
        None => text.to_string(),
        Some((cut, _)) => format!("{}…", &text[..cut]),
    }
}

/// A Prometheus sample without labels, by name.
fn metric(text: &str, name: &str) -> Option<f64> {
    text.lines().find_map(|l| {
        let rest = l.strip_prefix(name)?;
        let value = rest.strip_prefix(' ')?;
        value.split_whitespace().next()?.parse().ok()
    })
}

/// What the tools need of `POST /v1/calibrations`'s answer.
#[derive(Debug, Clone, Deserialize)]
pub struct CreatedCalibration {
    pub id: String,
    pub hand_size_cm: f64,
    /// The mode the server made it in (its default when the request named none).
    #[serde(default)]
    pub mode: Option<CalibrationMode>,
}

/// How the tools calibrate a simulated user (`--mode`): the API's modes that need no
/// base person named.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum SimulatedMode {
    /// Between the two base persons nearest in hand size (the thesis's).
    #[default]
    Personalized,
    /// Every base person weighted by hand size, and the user's own fist (METHOD.md
    /// section 10).
    Adaptive,
}

impl SimulatedMode {
    /// The calibration mode asked for, whose JSON is the request's `mode`.
    pub fn mode(self) -> CalibrationMode {
        match self {
            SimulatedMode::Personalized => CalibrationMode::Personalized,
            SimulatedMode::Adaptive => CalibrationMode::Adaptive,
        }
    }
}

/// The body of a calibration from normalized fist frames.
pub fn calibration_body(user: &str, fist: &[Sensors], mode: SimulatedMode) -> serde_json::Value {
    let fist: Vec<[f64; 5]> = fist.iter().map(|s| (*s).into()).collect();
    serde_json::json!({ "user": user, "fist": fist, "mode": mode.mode() })
}

/// A stream's answer as far as the tools read it (angles and ratios skipped): an
/// estimate has no `type`, an error frame has `type` and `detail`.
#[derive(Deserialize)]
pub struct Answer<'a> {
    #[serde(rename = "type", borrow, default)]
    pub kind: Option<Cow<'a, str>>,
    pub seq: Option<u64>,
    pub t: Option<u64>,
    #[serde(borrow, default)]
    pub detail: Option<Cow<'a, str>>,
}

/// A close frame as a short text.
pub fn close_text(f: &Option<tokio_tungstenite::tungstenite::protocol::CloseFrame>) -> String {
    match f {
        Some(f) => format!(
            "the server closed the session: {} {}",
            u16::from(f.code),
            f.reason
        ),
        None => "the server closed the session without a code".into(),
    }
}

/// The close frame the tools end a finished session with (1000, normal), so the
/// server records how it ended.
pub fn normal_close() -> tokio_tungstenite::tungstenite::protocol::CloseFrame {
    tokio_tungstenite::tungstenite::protocol::CloseFrame {
        code: tokio_tungstenite::tungstenite::protocol::frame::coding::CloseCode::Normal,
        reason: "done".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoint_accepts_both_schemes() {
        let e = Endpoint::parse("ws://127.0.0.1:8080/", None).unwrap();
        assert_eq!(e.http, "http://127.0.0.1:8080");
        assert_eq!(
            e.stream_url("abc"),
            "ws://127.0.0.1:8080/v1/calibrations/abc/stream"
        );
        let e = Endpoint::parse("http://h:1", None).unwrap();
        assert_eq!(e.ws, "ws://h:1");
        assert!(Endpoint::parse("127.0.0.1:8080", None).is_err());
        assert!(Endpoint::parse("http://", None).is_err());
    }

    #[test]
    fn error_answers_show_the_servers_problem() {
        let not_found = 404;
        let body = br#"{"type":"urn:handfit:problem:not_found","title":"Not found","status":404,"detail":"no calibration \"x\"","code":"not_found"}"#;
        assert_eq!(
            problem_text(not_found, body),
            r#"not_found: no calibration "x""#
        );
        assert_eq!(problem_text(not_found, b""), "Not Found");
        assert_eq!(problem_text(not_found, b" gone \n"), "gone");
        let long = "x".repeat(ANSWER_SHOWN + 1);
        assert!(problem_text(not_found, long.as_bytes()).ends_with("x…"));
    }

    #[test]
    fn reads_unlabelled_metrics() {
        let text = "# HELP x\nprocess_resident_memory_bytes 123456\nhandfit_sessions_open 3\nhandfit_sessions_open_total 9\n";
        assert_eq!(
            metric(text, "process_resident_memory_bytes"),
            Some(123456.0)
        );
        assert_eq!(metric(text, "handfit_sessions_open"), Some(3.0));
        assert_eq!(metric(text, "missing"), None);
    }
}
