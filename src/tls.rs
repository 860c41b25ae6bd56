//! HTTPS and `wss://` for `handfit serve --tls-cert FILE --tls-key FILE`: the
//! certificate and key read from PEM files ([`load_pair`]), what the server does with
//! each connection to its TLS port ([`TlsPort::accept`]: the first byte, then the
//! handshake, both within the header read timeout, in the connection's own task), and
//! the reload of the pair on SIGHUP or when either file changes ([`TlsServer::watch`]).
//!
//! A reload swaps the certified key that the resolver hands to *new* handshakes; a
//! connection already set up keeps the keys it negotiated, so open requests and
//! WebSocket streams are untouched. A pair that fails to load is logged and counted,
//! and the pair in use is kept.
//!
//! rustls with its `ring` provider, TLS 1.2 and 1.3; ALPN offers `http/1.1` only, as
//! the server speaks HTTP/1.1 (a client that offers only `h2` is refused in the
//! handshake; one that offers no ALPN is served).
use crate::config::{TlsFiles, defaults};
use crate::metrics::{Metrics, ReloadTrigger};
use hyper_util::rt::{TokioIo, TokioTimer};
use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer};
use rustls::server::{ClientHello, ResolvesServerCert};
use rustls::sign::CertifiedKey;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::{Arc, RwLock};
use std::time::{Duration, SystemTime};
use tokio::net::TcpStream;
use tokio::time::Instant;
use tokio_rustls::rustls;

/// The content type of a TLS handshake record (RFC 8446 section 5.1), the first byte a
/// TLS client sends; an HTTP request starts with a method's letter instead.
pub const HANDSHAKE_RECORD: u8 = 0x16;

/// True when a connection whose first byte is `first` starts a TLS handshake.
pub fn is_tls_handshake(first: u8) -> bool {
    first == HANDSHAKE_RECORD
}

/// Why a certificate and key could not be used; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum TlsError {
    #[error("cannot read the TLS {what} file {}", path.display())]
    Read {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("the TLS {what} file {} is not valid PEM", path.display())]
    Pem {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: rustls::pki_types::pem::Error,
    },
    #[error(
        "the TLS certificate file {} holds no certificate (a PEM block `-----BEGIN CERTIFICATE-----`)",
        .0.display()
    )]
    NoCertificate(PathBuf),
    #[error(
        "the TLS key file {} holds no private key (a PEM block `-----BEGIN PRIVATE KEY-----`, `RSA PRIVATE KEY` or `EC PRIVATE KEY`)",
        .0.display()
    )]
    NoKey(PathBuf),
    #[error("the private key in the TLS key file {} cannot be used", path.display())]
    BadKey {
        path: PathBuf,
        #[source]
        source: rustls::Error,
    },
    #[error(
        "the TLS key file {} does not go with the certificate of {} (or the certificate cannot be read)",
        key.display(),
        cert.display()
    )]
    Mismatch {
        cert: PathBuf,
        key: PathBuf,
        #[source]
        source: rustls::Error,
    },
    #[error("cannot set up TLS")]
    Setup(#[source] rustls::Error),
}

/// The crypto provider every TLS setup of the server and the tools uses: *ring*.
///
/// Chosen over rustls's default, aws-lc-rs, to keep the build lean (aws-lc-rs compiles
/// a large C library with cmake). rustls 0.23.48 marks it deprecated because *ring* has
/// no post-quantum key exchange: the key exchange here is the classical X25519, P-256
/// or P-384, which every client in use speaks. Moving to aws-lc-rs is the features of
/// `tokio-rustls` and this function.
#[allow(deprecated)]
pub fn provider() -> Arc<rustls::crypto::CryptoProvider> {
    Arc::new(rustls::crypto::ring::default_provider())
}

/// Reads a PEM file whole, naming it in the error.
fn read(what: &'static str, path: &Path) -> Result<Vec<u8>, TlsError> {
    std::fs::read(path).map_err(|source| TlsError::Read {
        what,
        path: path.to_path_buf(),
        source,
    })
}

/// Every certificate of a PEM file, in order; none is an error.
pub fn load_certificates(path: &Path) -> Result<Vec<CertificateDer<'static>>, TlsError> {
    let pem = read("certificate", path)?;
    let certs = CertificateDer::pem_slice_iter(&pem)
        .collect::<Result<Vec<_>, _>>()
        .map_err(|source| TlsError::Pem {
            what: "certificate",
            path: path.to_path_buf(),
            source,
        })?;
    if certs.is_empty() {
        return Err(TlsError::NoCertificate(path.to_path_buf()));
    }
    Ok(certs)
}

/// The certificate chain and private key of `files`, checked to go together.
pub fn load_pair(files: &TlsFiles) -> Result<Arc<CertifiedKey>, TlsError> {
    let certs = load_certificates(&files.cert)?;
    let pem = read("key", &files.key)?;
    let key = match PrivateKeyDer::from_pem_slice(&pem) {
        Ok(key) => key,
        Err(rustls::pki_types::pem::Error::NoItemsFound) => {
            return Err(TlsError::NoKey(files.key.clone()));
        }
        Err(source) => {
            return Err(TlsError::Pem {
                what: "key",
                path: files.key.clone(),
                source,
            });
        }
    };
    let signing = provider()
        .key_provider
        .load_private_key(key)
        .map_err(|source| TlsError::BadKey {
            path: files.key.clone(),
            source,
        })?;
    let pair = CertifiedKey::new(certs, signing);
    match pair.keys_match() {
        // A key type whose public half rustls cannot compare: the handshake will tell.
        Ok(()) | Err(rustls::Error::InconsistentKeys(rustls::InconsistentKeys::Unknown)) => {
            Ok(Arc::new(pair))
        }
        Err(source) => Err(TlsError::Mismatch {
            cert: files.cert.clone(),
            key: files.key.clone(),
            source,
        }),
    }
}

/// Hands every new handshake the pair in use; a reload replaces it.
#[derive(Debug)]
struct Resolver {
    current: RwLock<Arc<CertifiedKey>>,
}

impl Resolver {
    fn get(&self) -> Arc<CertifiedKey> {
        self.current
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    fn set(&self, pair: Arc<CertifiedKey>) {
        *self.current.write().unwrap_or_else(|e| e.into_inner()) = pair;
    }
}

impl ResolvesServerCert for Resolver {
    fn resolve(&self, _hello: ClientHello<'_>) -> Option<Arc<CertifiedKey>> {
        Some(self.get())
    }
}

/// A file's modification time and length, or `None` while it cannot be read.
type Stamp = Option<(SystemTime, u64)>;

fn stamp(path: &Path) -> Stamp {
    let meta = std::fs::metadata(path).ok()?;
    Some((meta.modified().ok()?, meta.len()))
}

/// The server's TLS: the files, the pair in use and the rustls setup that hands it out.
pub struct TlsServer {
    files: TlsFiles,
    resolver: Arc<Resolver>,
    config: Arc<rustls::ServerConfig>,
    #[cfg(unix)]
    hangup: Option<tokio::signal::unix::Signal>,
}

impl TlsServer {
    /// Loads the pair of `files` (an error names the file at fault) and starts
    /// listening for SIGHUP, so that one sent any time after this reloads rather than
    /// ends the process. Must be called inside a Tokio runtime.
    pub fn load(files: TlsFiles) -> Result<TlsServer, TlsError> {
        let resolver = Arc::new(Resolver {
            current: RwLock::new(load_pair(&files)?),
        });
        let mut config = rustls::ServerConfig::builder_with_provider(provider())
            .with_safe_default_protocol_versions()
            .map_err(TlsError::Setup)?
            .with_no_client_auth()
            .with_cert_resolver(resolver.clone());
        config.alpn_protocols = vec![b"http/1.1".to_vec()];
        #[cfg(unix)]
        let hangup = {
            use tokio::signal::unix::{SignalKind, signal};
            match signal(SignalKind::hangup()) {
                Ok(s) => Some(s),
                Err(e) => {
                    tracing::warn!(error = %e, "cannot listen for SIGHUP: the TLS files are reloaded only when they change");
                    None
                }
            }
        };
        Ok(TlsServer {
            files,
            resolver,
            config: Arc::new(config),
            #[cfg(unix)]
            hangup,
        })
    }

    pub fn files(&self) -> &TlsFiles {
        &self.files
    }

    /// The end-entity certificate new handshakes get now.
    pub fn certificate(&self) -> CertificateDer<'static> {
        self.resolver.get().cert[0].clone()
    }

    /// Loads the files again; on success new handshakes get the new pair, on failure
    /// the pair in use stays.
    pub fn reload(&self) -> Result<(), TlsError> {
        self.resolver.set(load_pair(&self.files)?);
        Ok(())
    }

    /// What [`crate::app::run`] hands each accepted connection to; a handshake (and
    /// the first byte before it) must be done within `timeout`.
    pub fn port(&self, timeout: Duration) -> TlsPort {
        let mut refusal = hyper::server::conn::http1::Builder::new();
        refusal
            .timer(TokioTimer::new())
            .header_read_timeout(timeout)
            .max_header_size(defaults::HEADER_LIMIT)
            .keep_alive(false);
        TlsPort {
            acceptor: tokio_rustls::TlsAcceptor::from(self.config.clone()),
            refusal,
            timeout,
        }
    }

    /// Reloads the pair on SIGHUP, and when the modification time or length of either
    /// file changes (looked at every [`defaults::TLS_RELOAD_POLL`]); logs and counts
    /// each reload in `metrics`, by what triggered it. Runs until dropped.
    pub async fn watch(mut self, metrics: Arc<Metrics>) {
        let stamps = |files: &TlsFiles| (stamp(&files.cert), stamp(&files.key));
        let mut seen = stamps(&self.files);
        let period = defaults::TLS_RELOAD_POLL;
        let mut poll = tokio::time::interval_at(Instant::now() + period, period);
        poll.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            let trigger = tokio::select! {
                () = self.hangup() => ReloadTrigger::Signal,
                _ = poll.tick() => {
                    if stamps(&self.files) == seen {
                        continue;
                    }
                    ReloadTrigger::FileChange
                }
            };
            let reason = match trigger {
                ReloadTrigger::Signal => "SIGHUP",
                ReloadTrigger::FileChange => "the files changed",
            };
            // Taken before reading: a change made while reading is seen next time.
            seen = stamps(&self.files);
            let (cert, key) = (self.files.cert.display(), self.files.key.display());
            match self.reload() {
                Ok(()) => {
                    metrics.tls_reloaded(trigger);
                    tracing::info!(%cert, %key, reason, "TLS certificate reloaded: new connections get it, open ones keep theirs");
                }
                Err(e) => {
                    metrics.tls_reload_failed(trigger);
                    tracing::warn!(
                        %cert, %key, reason,
                        error = %crate::error_chain::chain(&e),
                        "TLS certificate not reloaded: the one in use stays"
                    );
                }
            }
        }
    }

    /// The next SIGHUP; never, where there is none to listen for.
    async fn hangup(&mut self) {
        #[cfg(unix)]
        if let Some(s) = self.hangup.as_mut()
            && s.recv().await.is_some()
        {
            return;
        }
        std::future::pending::<()>().await
    }
}

/// A connection's way into the server on the TLS port.
#[derive(Clone)]
pub struct TlsPort {
    acceptor: tokio_rustls::TlsAcceptor,
    /// Answers plain HTTP: one request, then the connection is closed.
    refusal: hyper::server::conn::http1::Builder,
    timeout: Duration,
}

impl TlsPort {
    /// The connection, TLS set up; `None` when it was plain HTTP (answered 400, see
    /// [`refusal`]), sent nothing, or did not finish the handshake within the timeout
    /// (each logged at debug level: scanners do all three).
    pub async fn accept(
        &self,
        stream: TcpStream,
        peer: SocketAddr,
    ) -> Option<tokio_rustls::server::TlsStream<TcpStream>> {
        let deadline = Instant::now() + self.timeout;
        let mut first = [0u8; 1];
        match tokio::time::timeout_at(deadline, stream.peek(&mut first)).await {
            Ok(Ok(1..)) => {}
            Ok(Ok(0)) => return None,
            Ok(Err(e)) => {
                tracing::debug!(%peer, error = %e, "connection failed before its first byte");
                return None;
            }
            Err(_) => {
                tracing::debug!(%peer, "connection sent nothing within the header read timeout");
                return None;
            }
        }
        if !is_tls_handshake(first[0]) {
            tracing::debug!(%peer, "plain HTTP on the TLS port: answered 400");
            let _ = tokio::time::timeout_at(deadline, self.refuse(stream)).await;
            return None;
        }
        match tokio::time::timeout_at(deadline, self.acceptor.accept(stream)).await {
            Ok(Ok(tls)) => Some(tls),
            Ok(Err(e)) => {
                tracing::debug!(%peer, error = %e, "TLS handshake failed");
                None
            }
            Err(_) => {
                tracing::debug!(%peer, "TLS handshake not done within the header read timeout");
                None
            }
        }
    }

    /// Reads the plain request's head (hyper, with the server's head limits) and
    /// answers it with [`refusal`], then closes.
    async fn refuse(&self, stream: TcpStream) {
        let local = stream.local_addr().ok();
        let service = hyper::service::service_fn(move |req: hyper::Request<_>| {
            let host = req
                .headers()
                .get(hyper::header::HOST)
                .and_then(|h| h.to_str().ok())
                .map(str::to_string)
                .or_else(|| local.map(|a| a.to_string()));
            std::future::ready(Ok::<_, std::convert::Infallible>(refusal(host.as_deref())))
        });
        let _ = self
            .refusal
            .serve_connection(TokioIo::new(stream), service)
            .await;
    }
}

/// The answer to plain HTTP on the TLS port: `400`, `Connection: close`, and a body
/// naming the `https://` URL to use. `host` is the request's `Host` (or the address
/// it reached), used only when it is a plain `host[:port]` of at most 255 characters.
pub fn refusal(host: Option<&str>) -> hyper::Response<axum::body::Body> {
    let host = host
        .map(str::trim)
        .filter(|h| {
            h.len() <= 255
                && !h.is_empty()
                && h.parse::<hyper::http::uri::Authority>()
                    .is_ok_and(|a| a.as_str() == *h && !h.contains('@'))
        })
        .unwrap_or("HOST:PORT");
    let body = format!(
        "This port speaks HTTPS, not plain HTTP: use https://{host}/ (and wss://{host}/ for streams).\n"
    );
    let mut res = hyper::Response::new(axum::body::Body::from(body));
    *res.status_mut() = hyper::StatusCode::BAD_REQUEST;
    let headers = res.headers_mut();
    headers.insert(
        hyper::header::CONTENT_TYPE,
        hyper::header::HeaderValue::from_static("text/plain; charset=utf-8"),
    );
    headers.insert(
        hyper::header::CONNECTION,
        hyper::header::HeaderValue::from_static("close"),
    );
    res
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bytes a real TLS client sends first (rustls's ClientHello).
    fn client_hello() -> Vec<u8> {
        let roots = rustls::RootCertStore::empty();
        let config = rustls::ClientConfig::builder_with_provider(provider())
            .with_safe_default_protocol_versions()
            .unwrap()
            .with_root_certificates(roots)
            .with_no_client_auth();
        let name = rustls::pki_types::ServerName::try_from("localhost").unwrap();
        let mut conn = rustls::ClientConnection::new(Arc::new(config), name).unwrap();
        let mut out = Vec::new();
        conn.write_tls(&mut out).unwrap();
        out
    }

    #[test]
    fn the_first_byte_tells_a_handshake_from_plain_http() {
        let hello = client_hello();
        assert!(hello.len() > 5, "{hello:?}");
        assert!(
            is_tls_handshake(hello[0]),
            "a ClientHello starts {hello:02x?}"
        );
        for plain in [
            &b"GET / HTTP/1.1\r\n"[..],
            b"POST /v1/calibrations HTTP/1.1\r\n",
            b"PRI * HTTP/2.0\r\n",
            b"OPTIONS * HTTP/1.1\r\n",
            b"\r\nGET / HTTP/1.1\r\n",
            // an SSLv2-style hello, and a TLS alert record: not a handshake either
            &[0x80, 0x2e, 0x01],
            &[0x15, 0x03, 0x03],
        ] {
            assert!(!is_tls_handshake(plain[0]), "{plain:02x?}");
        }
    }

    #[test]
    fn the_refusal_names_the_https_url_and_closes() {
        let res = refusal(Some("gloves.example:8443"));
        assert_eq!(res.status(), 400);
        assert_eq!(res.headers()["connection"], "close");
        assert_eq!(res.headers()["content-type"], "text/plain; charset=utf-8");
        let body =
            futures_util::FutureExt::now_or_never(axum::body::to_bytes(res.into_body(), 4096))
                .unwrap()
                .unwrap();
        let text = String::from_utf8(body.to_vec()).unwrap();
        assert!(
            text.contains("speaks HTTPS") && text.contains("https://gloves.example:8443/"),
            "{text}"
        );
        for odd in ["a b", "u@h", "h/x", "", &"h".repeat(300)] {
            let res = refusal(Some(odd));
            let body =
                futures_util::FutureExt::now_or_never(axum::body::to_bytes(res.into_body(), 4096))
                    .unwrap()
                    .unwrap();
            let text = String::from_utf8(body.to_vec()).unwrap();
            assert!(text.contains("https://HOST:PORT/"), "{odd:?}: {text}");
        }
    }

    struct Pair {
        _dir: tempfile::TempDir,
        files: TlsFiles,
    }

    fn pair(name: &str) -> (String, String) {
        let c = rcgen::generate_simple_self_signed(vec![name.to_string()]).unwrap();
        (c.cert.pem(), c.signing_key.serialize_pem())
    }

    fn written(cert: &str, key: &str) -> Pair {
        let dir = tempfile::tempdir().unwrap();
        let files = TlsFiles {
            cert: dir.path().join("cert.pem"),
            key: dir.path().join("key.pem"),
        };
        std::fs::write(&files.cert, cert).unwrap();
        std::fs::write(&files.key, key).unwrap();
        Pair { _dir: dir, files }
    }

    #[test]
    fn a_pair_that_cannot_be_used_names_its_file() {
        let (cert, key) = pair("localhost");
        assert!(load_pair(&written(&cert, &key).files).is_ok());
        let text = |p: &Pair| crate::error_chain::chain(&load_pair(&p.files).unwrap_err());

        let missing = written(&cert, &key);
        std::fs::remove_file(&missing.files.key).unwrap();
        let e = text(&missing);
        assert!(
            e.starts_with("cannot read the TLS key file ") && e.contains("key.pem"),
            "{e}"
        );

        let e = text(&written("not a certificate\n", &key));
        assert!(
            e.contains("holds no certificate") && e.contains("cert.pem"),
            "{e}"
        );
        let e = text(&written(&key, &key));
        assert!(
            e.contains("holds no certificate"),
            "a key is no certificate: {e}"
        );
        let e = text(&written(&cert, &cert));
        assert!(
            e.contains("holds no private key") && e.contains("key.pem"),
            "{e}"
        );
        let broken = cert.replace("-----END CERTIFICATE-----", "");
        let e = text(&written(&broken, &key));
        assert!(
            e.contains("is not valid PEM") && e.contains("cert.pem"),
            "{e}"
        );

        let (_, other_key) = pair("localhost");
        let e = text(&written(&cert, &other_key));
        assert!(
            e.contains("does not go with the certificate") && e.contains("key.pem"),
            "{e}"
        );
    }

    #[tokio::test]
    async fn a_reload_that_fails_keeps_the_pair_in_use() {
        let (cert, key) = pair("first.example");
        let p = written(&cert, &key);
        let tls = TlsServer::load(p.files.clone()).unwrap();
        let first = tls.certificate();
        std::fs::write(&p.files.cert, "garbage").unwrap();
        assert!(tls.reload().is_err());
        assert_eq!(tls.certificate(), first);
        let (cert, key) = pair("second.example");
        std::fs::write(&p.files.cert, &cert).unwrap();
        std::fs::write(&p.files.key, &key).unwrap();
        tls.reload().unwrap();
        assert_ne!(tls.certificate(), first);
        assert_eq!(
            tls.certificate(),
            load_certificates(&p.files.cert).unwrap()[0]
        );
    }
}
