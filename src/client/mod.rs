//! The client side of the tools (`handfit replay`, `load`, `soak`, `bridge`), apart
//! from the server: URLs, TLS for `https://` and `wss://` servers ([`tls_config`]),
//! connecting a stream, reading its answers and close frames, the REST calls the tools
//! make (calibrations, principals, user erasure, metrics), and reopening a stream that
//! dropped ([`reconnect`]). Built with the `tools` feature.
//!
//! Writes (creating a calibration, enrolling one) are sent with an `Idempotency-Key`
//! drawn for each and retried with the same key on an answer that says to (503, 408,
//! 429) or none at all (the connection dropped, timed out or was refused), at most
//! [`WRITE_ATTEMPTS`] times with a growing pause (a `Retry-After` the server gives, up
//! to [`MAX_RETRY_PAUSE`]): the server answers a retry of a write it already made with
//! the first answer, so a write is made once however often it is sent.
pub mod reconnect;

use crate::estimation::Sensors;
use crate::store::CalibrationMode;
use serde::Deserialize;
use std::borrow::Cow;
use std::path::Path;
use std::sync::Arc;
use tokio::net::TcpStream;
use tokio_rustls::rustls;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::protocol::WebSocketConfig;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};

pub type ClientStream = WebSocketStream<MaybeTlsStream<TcpStream>>;

/// Times a write is sent at most before its error is given up on.
pub const WRITE_ATTEMPTS: u32 = 8;
/// The first pause before a retry; each next one is twice as long, up to the next.
const FIRST_RETRY_PAUSE: std::time::Duration = std::time::Duration::from_millis(250);
/// The longest pause between two attempts of a write.
pub const MAX_RETRY_PAUSE: std::time::Duration = std::time::Duration::from_secs(5);

/// Errors of the client tools, with what was being done.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    #[error(
        "bad URL {0:?}: give http://HOST:PORT or ws://HOST:PORT (https:// or wss:// for a server with TLS)"
    )]
    BadUrl(String),
    #[error(transparent)]
    CaFile(#[from] crate::tls::TlsError),
    #[error("a certificate of the CA file {path} cannot be trusted")]
    BadCa {
        path: String,
        #[source]
        source: rustls::Error,
    },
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

/// The TLS setup of the tools' connections (REST and streams alike): rustls with
/// *ring* ([`crate::tls::provider`]), ALPN `http/1.1` (the server's only protocol, and
/// the one a WebSocket upgrade needs behind a proxy that also speaks HTTP/2).
///
/// Trusted are Mozilla's root certificates, compiled in (webpki-roots), and with
/// `ca_file` the certificates of that PEM file too (a private CA, or a self-signed
/// server certificate). Compiled-in roots rather than the system's: the tools behave
/// the same on every machine and in a bare container, and read no system files; a
/// server whose certificate comes from a CA of one's own is reached with `--ca-file`.
pub fn tls_config(ca_file: Option<&Path>) -> Result<Arc<rustls::ClientConfig>, ClientError> {
    let mut roots = rustls::RootCertStore {
        roots: webpki_roots::TLS_SERVER_ROOTS.to_vec(),
    };
    if let Some(path) = ca_file {
        for cert in crate::tls::load_certificates(path)? {
            roots.add(cert).map_err(|source| ClientError::BadCa {
                path: path.display().to_string(),
                source,
            })?;
        }
    }
    let mut config = rustls::ClientConfig::builder_with_provider(crate::tls::provider())
        .with_safe_default_protocol_versions()
        .map_err(|e| ClientError::Other(format!("cannot set up TLS: {e}")))?
        .with_root_certificates(roots)
        .with_no_client_auth();
    config.alpn_protocols = vec![b"http/1.1".to_vec()];
    Ok(Arc::new(config))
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

/// The server's base as `http://HOST:PORT` and `ws://HOST:PORT` (or `https://` and
/// `wss://`), from either form, and the TLS setup its connections use.
#[derive(Debug, Clone)]
pub struct Endpoint {
    pub http: String,
    pub ws: String,
    /// A client token, sent as `Authorization: Bearer` on every request.
    pub token: Option<String>,
    /// For `https://` and `wss://`; the compiled-in roots unless
    /// [`Endpoint::with_ca_file`] adds others.
    pub tls: Arc<rustls::ClientConfig>,
}

impl Endpoint {
    /// `http://`, `ws://`, `https://` or `wss://` and `HOST:PORT`; `https` goes with
    /// `wss`, `http` with `ws`.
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
        let host = http.split_once("://").map_or("", |(_, host)| host);
        if host.is_empty() {
            return Err(ClientError::BadUrl(url.to_string()));
        }
        Ok(Endpoint {
            http,
            ws,
            token,
            tls: tls_config(None)?,
        })
    }

    /// Trusts the certificates of the PEM file `ca_file` too (`--ca-file`).
    pub fn with_ca_file(self, ca_file: Option<&Path>) -> Result<Endpoint, ClientError> {
        match ca_file {
            None => Ok(self),
            Some(path) => Ok(Endpoint {
                tls: tls_config(Some(path))?,
                ..self
            }),
        }
    }

    /// True for an `https://` (and `wss://`) server.
    pub fn is_tls(&self) -> bool {
        self.http.starts_with("https://")
    }

    /// An HTTP client for this server: its TLS setup; the caller adds timeouts.
    pub fn http_client(&self) -> reqwest::ClientBuilder {
        reqwest::Client::builder().use_preconfigured_tls(rustls::ClientConfig::clone(&self.tls))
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
        let tls = tokio_tungstenite::Connector::Rustls(self.tls.clone());
        let (ws, _) =
            tokio_tungstenite::connect_async_tls_with_config(req, Some(config), true, Some(tls))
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
        self.answer_of(what, request.send().await).await
    }

    /// A write (`request` builds it anew for each attempt) sent with an
    /// `Idempotency-Key` and retried as the module's header says; its answer.
    async fn write(
        &self,
        what: &str,
        request: impl Fn() -> reqwest::RequestBuilder,
    ) -> Result<String, ClientError> {
        let key = uuid::Uuid::new_v4().to_string();
        let mut pause = FIRST_RETRY_PAUSE;
        let mut attempt = 1;
        loop {
            let sent = request().header("Idempotency-Key", &key).send().await;
            let retry_after = match &sent {
                Ok(res) if [503, 408, 429].contains(&res.status().as_u16()) => Some(
                    res.headers()
                        .get(reqwest::header::RETRY_AFTER)
                        .and_then(|v| v.to_str().ok()?.parse::<u64>().ok())
                        .map(std::time::Duration::from_secs),
                ),
                Ok(_) => None,
                Err(e) if e.is_connect() || e.is_timeout() || e.is_request() => Some(None),
                Err(_) => None,
            };
            match retry_after {
                Some(after) if attempt < WRITE_ATTEMPTS => {
                    tokio::time::sleep(after.unwrap_or(pause).min(MAX_RETRY_PAUSE)).await;
                    pause = (pause * 2).min(MAX_RETRY_PAUSE);
                    attempt += 1;
                }
                _ => return self.answer_of(what, sent).await,
            }
        }
    }

    /// The answer's text, or an error that says `what` was being done and what the
    /// server said.
    async fn answer_of(
        &self,
        what: &str,
        sent: Result<reqwest::Response, reqwest::Error>,
    ) -> Result<String, ClientError> {
        let http = |source| ClientError::Http {
            what: what.to_string(),
            source,
        };
        let res = sent.map_err(http)?;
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
        let request = || {
            self.request(client, reqwest::Method::POST, "/v1/calibrations")
                .json(body)
        };
        let text = self.write(what, request).await?;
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
        let request = || {
            self.request(client, reqwest::Method::POST, &path)
                .json(body)
        };
        let text = self.write(&what, request).await?;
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

    /// A server that answers 503 (with `Retry-After: 0`) twice, then 201, and records
    /// the `Idempotency-Key` of every attempt.
    #[tokio::test]
    async fn a_write_is_retried_with_its_key_until_answered() {
        use std::sync::{Arc, Mutex};
        let keys: Arc<Mutex<Vec<String>>> = Arc::default();
        let seen = keys.clone();
        let app = axum::Router::new().route(
            "/v1/calibrations",
            axum::routing::post(move |headers: axum::http::HeaderMap| {
                let seen = seen.clone();
                async move {
                    let mut keys = seen.lock().unwrap();
                    keys.push(headers["idempotency-key"].to_str().unwrap().to_string());
                    if keys.len() < 3 {
                        (
                            axum::http::StatusCode::SERVICE_UNAVAILABLE,
                            [("retry-after", "0")],
                            String::new(),
                        )
                    } else {
                        (
                            axum::http::StatusCode::CREATED,
                            [("retry-after", "0")],
                            r#"{"id":"c1","model":{"motions":{}}}"#.to_string(),
                        )
                    }
                }
            }),
        );
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        tokio::spawn(async move { axum::serve(listener, app).await });
        let e = Endpoint::parse(&format!("http://{addr}"), None).unwrap();
        let text = e
            .write("creating", || {
                reqwest::Client::new()
                    .post(format!("http://{addr}/v1/calibrations"))
                    .json(&serde_json::json!({}))
            })
            .await
            .unwrap();
        assert!(text.contains("c1"), "{text}");
        let keys = keys.lock().unwrap();
        assert_eq!(keys.len(), 3);
        assert!(keys.iter().all(|k| *k == keys[0]), "{keys:?}");
        assert!(uuid::Uuid::parse_str(&keys[0]).is_ok());
    }

    #[test]
    fn endpoint_accepts_both_schemes() {
        let e = Endpoint::parse("ws://127.0.0.1:8080/", None).unwrap();
        assert_eq!(e.http, "http://127.0.0.1:8080");
        assert_eq!(
            e.stream_url("abc"),
            "ws://127.0.0.1:8080/v1/calibrations/abc/stream"
        );
        assert!(!e.is_tls());
        let e = Endpoint::parse("http://h:1", None).unwrap();
        assert_eq!(e.ws, "ws://h:1");
        assert!(Endpoint::parse("127.0.0.1:8080", None).is_err());
        assert!(Endpoint::parse("http://", None).is_err());
        assert!(Endpoint::parse("https://", None).is_err());
        assert!(Endpoint::parse("wss:///", None).is_err());
        assert!(Endpoint::parse("ftp://h:1", None).is_err());
    }

    /// https goes with wss, whichever is given, and never with plain ws.
    #[test]
    fn https_servers_stream_over_wss() {
        let e = Endpoint::parse("https://gloves.example:8443/", None).unwrap();
        assert_eq!(e.http, "https://gloves.example:8443");
        assert_eq!(e.ws, "wss://gloves.example:8443");
        assert_eq!(
            e.stream_url("abc"),
            "wss://gloves.example:8443/v1/calibrations/abc/stream"
        );
        assert!(e.is_tls());
        let e = Endpoint::parse("wss://gloves.example", None).unwrap();
        assert_eq!(e.http, "https://gloves.example");
        assert!(e.is_tls());
        assert_eq!(e.tls.alpn_protocols, vec![b"http/1.1".to_vec()]);
    }

    /// A handshake with a server whose certificate only the CA file vouches for: it
    /// fails on the compiled-in roots and succeeds with `--ca-file`.
    #[tokio::test]
    async fn a_ca_file_is_trusted_besides_the_compiled_in_roots() {
        let dir = tempfile::tempdir().unwrap();
        let server = rcgen::generate_simple_self_signed(vec!["gloves.example".into()]).unwrap();
        let ca_file = dir.path().join("ca.pem");
        std::fs::write(&ca_file, server.cert.pem()).unwrap();
        let server_config = rustls::ServerConfig::builder_with_provider(crate::tls::provider())
            .with_safe_default_protocol_versions()
            .unwrap()
            .with_no_client_auth()
            .with_single_cert(
                vec![server.cert.der().clone()],
                rustls::pki_types::PrivateKeyDer::try_from(server.signing_key.serialize_der())
                    .unwrap(),
            )
            .unwrap();
        let acceptor = tokio_rustls::TlsAcceptor::from(Arc::new(server_config));
        let handshake = |client: Arc<rustls::ClientConfig>| {
            let acceptor = acceptor.clone();
            async move {
                let (a, b) = tokio::io::duplex(64 * 1024);
                let name = rustls::pki_types::ServerName::try_from("gloves.example").unwrap();
                let connector = tokio_rustls::TlsConnector::from(client);
                let (client, _server) =
                    tokio::join!(connector.connect(name, a), acceptor.accept(b));
                client.map(drop)
            }
        };
        let plain = Endpoint::parse("https://gloves.example", None).unwrap();
        let refused = handshake(plain.tls.clone()).await.unwrap_err();
        assert!(
            refused.to_string().contains("UnknownIssuer"),
            "not trusted by the compiled-in roots: {refused}"
        );
        let with = plain.clone().with_ca_file(Some(&ca_file)).unwrap();
        handshake(with.tls.clone())
            .await
            .expect("trusted with the CA file");

        let missing = dir.path().join("nothing.pem");
        let e = plain.clone().with_ca_file(Some(&missing)).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("cannot read the TLS certificate file")
                && e.to_string().contains("nothing.pem"),
            "{e}"
        );
        std::fs::write(&missing, "no PEM here").unwrap();
        let e = plain.with_ca_file(Some(&missing)).unwrap_err();
        assert!(e.to_string().contains("holds no certificate"), "{e}");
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
