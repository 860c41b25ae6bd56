//! HTTPS and `wss://` over the real binary (`--tls-cert`, `--tls-key`), with a CA and
//! server certificates made at test time: REST and streams over TLS, plain HTTP on the
//! TLS port answered 400 and closed, the certificate reloaded on a file change and on
//! SIGHUP while an open stream goes on answering, a pair that fails to load leaving the
//! one in use, start errors that name the file, and `handfit replay` over `wss://` with
//! `--ca-file`.

use crate::common::{TestServer, Ws, answer, fixed_calibration};
use futures_util::SinkExt;
use handfit::tls::provider;
use rcgen::{CertificateParams, Issuer, KeyPair};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, SystemTime};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio_rustls::rustls;
use tokio_rustls::rustls::pki_types::{CertificateDer, ServerName};
use tokio_tungstenite::tungstenite::Message;

/// How long a test waits for the server to take a new certificate: far more than its
/// 2 s look at the files, so that only a reload that never happens fails it.
const RELOAD_WAIT: Duration = Duration::from_secs(60);

/// The certificate files are padded to these sizes, so that one pair can replace
/// another with the same length and modification time: then only SIGHUP reloads it.
const CERT_FILE_SIZE: usize = 4096;
const KEY_FILE_SIZE: usize = 1024;

/// A CA of the test's own, which signs the server certificates.
struct Ca {
    issuer: Issuer<'static, KeyPair>,
    pem: String,
    der: CertificateDer<'static>,
}

/// A server certificate (for 127.0.0.1 and localhost) and its key, as PEM.
struct Leaf {
    cert: String,
    key: String,
    der: CertificateDer<'static>,
}

impl Ca {
    fn new() -> Ca {
        let mut params = CertificateParams::new(Vec::new()).unwrap();
        params.is_ca = rcgen::IsCa::Ca(rcgen::BasicConstraints::Unconstrained);
        params
            .distinguished_name
            .push(rcgen::DnType::CommonName, "handfit test CA");
        let key = KeyPair::generate().unwrap();
        let cert = params.self_signed(&key).unwrap();
        Ca {
            pem: cert.pem(),
            der: cert.der().clone(),
            issuer: Issuer::new(params, key),
        }
    }

    fn leaf(&self, name: &str) -> Leaf {
        let mut params =
            CertificateParams::new(vec!["127.0.0.1".to_string(), "localhost".to_string()]).unwrap();
        params
            .distinguished_name
            .push(rcgen::DnType::CommonName, name);
        let key = KeyPair::generate().unwrap();
        let cert = params.signed_by(&key, &self.issuer).unwrap();
        Leaf {
            cert: cert.pem(),
            key: key.serialize_pem(),
            der: cert.der().clone(),
        }
    }

    /// A rustls client that trusts this CA only, offering `alpn`.
    fn client(&self, alpn: &[&[u8]]) -> Arc<rustls::ClientConfig> {
        let mut roots = rustls::RootCertStore::empty();
        roots.add(self.der.clone()).unwrap();
        let mut config = rustls::ClientConfig::builder_with_provider(provider())
            .with_safe_default_protocol_versions()
            .unwrap()
            .with_root_certificates(roots)
            .with_no_client_auth();
        config.alpn_protocols = alpn.iter().map(|p| p.to_vec()).collect();
        Arc::new(config)
    }

    /// An HTTP client that trusts this CA only.
    fn http(&self) -> reqwest::Client {
        reqwest::Client::builder()
            .tls_built_in_root_certs(false)
            .add_root_certificate(reqwest::Certificate::from_pem(self.pem.as_bytes()).unwrap())
            .timeout(Duration::from_secs(30))
            .pool_idle_timeout(Duration::from_secs(2))
            .build()
            .unwrap()
    }
}

/// `text` and then newlines up to `size` bytes (PEM readers skip lines outside blocks).
fn padded(text: &str, size: usize) -> Vec<u8> {
    assert!(text.len() <= size, "{} > {size}", text.len());
    let mut out = text.as_bytes().to_vec();
    out.resize(size, b'\n');
    out
}

/// Where the server's certificate and key live.
struct Files {
    dir: tempfile::TempDir,
    cert: PathBuf,
    key: PathBuf,
}

impl Files {
    fn new(leaf: &Leaf) -> Files {
        let dir = tempfile::tempdir().unwrap();
        let files = Files {
            cert: dir.path().join("cert.pem"),
            key: dir.path().join("key.pem"),
            dir,
        };
        files.replace(leaf, None);
        files
    }

    /// Puts `leaf` in place, each file by a rename (so the server never reads half a
    /// file), key first. With `mtime`, the new files get it before they are renamed.
    fn replace(&self, leaf: &Leaf, mtime: Option<(SystemTime, SystemTime)>) {
        let put = |path: &Path, bytes: Vec<u8>, mtime: Option<SystemTime>| {
            let tmp = self.dir.path().join("next.tmp");
            std::fs::write(&tmp, bytes).unwrap();
            if let Some(t) = mtime {
                std::fs::File::options()
                    .write(true)
                    .open(&tmp)
                    .unwrap()
                    .set_modified(t)
                    .unwrap();
            }
            std::fs::rename(&tmp, path).unwrap();
        };
        put(
            &self.key,
            padded(&leaf.key, KEY_FILE_SIZE),
            mtime.map(|m| m.1),
        );
        put(
            &self.cert,
            padded(&leaf.cert, CERT_FILE_SIZE),
            mtime.map(|m| m.0),
        );
    }

    /// The files' modification times (certificate, key).
    fn mtimes(&self) -> (SystemTime, SystemTime) {
        let m = |p: &Path| std::fs::metadata(p).unwrap().modified().unwrap();
        (m(&self.cert), m(&self.key))
    }

    fn args(&self) -> Vec<String> {
        vec![
            "--tls-cert".into(),
            self.cert.display().to_string(),
            "--tls-key".into(),
            self.key.display().to_string(),
        ]
    }
}

/// A server of our own on `files` with these flags besides, its HTTP client trusting
/// `ca`; `None` against an outside server (which has no certificate of ours).
fn tls_server(ca: &Ca, files: &Files, extra: &[&str]) -> Option<TestServer> {
    let mut args: Vec<String> = files.args();
    args.extend(extra.iter().map(|s| s.to_string()));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let mut server =
        TestServer::start_local_only("serves TLS with its own certificate", &args, &[])?;
    assert!(
        server.url.starts_with("https://127.0.0.1:"),
        "{}",
        server.url
    );
    server.client = ca.http();
    Some(server)
}

fn port(server: &TestServer) -> u16 {
    server.url.rsplit(':').next().unwrap().parse().unwrap()
}

/// A new TLS connection's handshake: the certificate the server presented and the
/// protocol it chose by ALPN.
async fn handshake(
    server: &TestServer,
    client: Arc<rustls::ClientConfig>,
) -> std::io::Result<(CertificateDer<'static>, Option<Vec<u8>>)> {
    let tcp = TcpStream::connect(("127.0.0.1", port(server))).await?;
    let name = ServerName::try_from("127.0.0.1").unwrap();
    let tls = tokio_rustls::TlsConnector::from(client)
        .connect(name, tcp)
        .await?;
    let (_, conn) = tls.get_ref();
    let cert = conn.peer_certificates().unwrap()[0].clone();
    Ok((cert, conn.alpn_protocol().map(<[u8]>::to_vec)))
}

/// Waits until new handshakes present `want`.
async fn presents(server: &TestServer, ca: &Ca, want: &CertificateDer<'static>, what: &str) {
    let deadline = tokio::time::Instant::now() + RELOAD_WAIT;
    loop {
        let (cert, _) = handshake(server, ca.client(&[])).await.unwrap();
        if &cert == want {
            return;
        }
        assert!(
            tokio::time::Instant::now() < deadline,
            "new connections did not get the {what} certificate within {RELOAD_WAIT:?}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

async fn connect_wss(server: &TestServer, ca: &Ca, id: &str) -> Ws {
    let url = server.ws_url(&format!("/v1/calibrations/{id}/stream"));
    assert!(url.starts_with("wss://"), "{url}");
    let connector = tokio_tungstenite::Connector::Rustls(ca.client(&[b"http/1.1"]));
    let (ws, _) =
        tokio_tungstenite::connect_async_tls_with_config(url, None, true, Some(connector))
            .await
            .expect("the wss:// stream opens");
    ws
}

/// Sends frames `seqs` and checks each is answered, in order, with angles.
async fn exchange(ws: &mut Ws, seqs: std::ops::Range<u64>) {
    for seq in seqs.clone() {
        let v = 10.0 + seq as f64;
        let frame = json!({ "seq": seq, "s": [v, v * 0.8, v, v * 0.8, v] });
        ws.send(Message::text(frame.to_string())).await.unwrap();
    }
    for seq in seqs {
        let a = answer(ws).await;
        assert_eq!(a["seq"], json!(seq), "{a}");
        assert_eq!(a["angles"].as_array().map(Vec::len), Some(5), "{a}");
    }
}

/// The reload counters of `GET /metrics`, by trigger.
const BY_FILES: &str = "handfit_tls_reloads_total{trigger=\"files\"}";
const BY_SIGNAL: &str = "handfit_tls_reloads_total{trigger=\"sighup\"}";
const FAILED_BY_FILES: &str = "handfit_tls_reload_failures_total{trigger=\"files\"}";
const FAILED_BY_SIGNAL: &str = "handfit_tls_reload_failures_total{trigger=\"sighup\"}";

/// A sample of `GET /metrics`, by its name and labels.
async fn metric(server: &TestServer, name: &str) -> f64 {
    server
        .metric(name)
        .await
        .unwrap_or_else(|| panic!("no {name} in /metrics"))
}

/// Everything `stream` sends until it closes; panics if it stays open a minute.
async fn read_until_closed(stream: &mut TcpStream) -> String {
    let mut out = Vec::new();
    tokio::time::timeout(Duration::from_secs(60), stream.read_to_end(&mut out))
        .await
        .expect("the server closes the connection")
        .unwrap();
    String::from_utf8_lossy(&out).into_owned()
}

#[tokio::test]
async fn rest_and_streams_work_over_https_and_wss() {
    let ca = Ca::new();
    let leaf = ca.leaf("first");
    let files = Files::new(&leaf);
    let Some(server) = tls_server(&ca, &files, &["--no-default-profiles"]) else {
        return;
    };
    let res = server.get("/healthz").send().await.unwrap();
    assert_eq!(res.status(), 200);
    assert_eq!(res.version(), reqwest::Version::HTTP_11);
    let (id, created) = fixed_calibration(&server, 17.0).await;
    assert_eq!(created["id"], json!(id));
    let mut ws = connect_wss(&server, &ca, &id).await;
    exchange(&mut ws, 0..20).await;

    // The server's own certificate, and HTTP/1.1 chosen from what a browser offers.
    let (cert, alpn) = handshake(&server, ca.client(&[b"h2", b"http/1.1"]))
        .await
        .unwrap();
    assert_eq!(cert, leaf.der);
    assert_eq!(alpn.as_deref(), Some(&b"http/1.1"[..]));
    // A client that speaks only HTTP/2 is refused in the handshake.
    assert!(handshake(&server, ca.client(&[b"h2"])).await.is_err());
    // One that does not trust the CA refuses the server.
    let stranger = Ca::new();
    let e = handshake(&server, stranger.client(&[])).await.unwrap_err();
    assert!(e.to_string().contains("invalid peer certificate"), "{e}");
    exchange(&mut ws, 20..30).await;
}

#[tokio::test]
async fn plain_http_on_the_tls_port_is_answered_400_and_closed() {
    let ca = Ca::new();
    let files = Files::new(&ca.leaf("first"));
    let Some(server) = tls_server(&ca, &files, &["--no-default-profiles"]) else {
        return;
    };
    let port = port(&server);
    let mut tcp = TcpStream::connect(("127.0.0.1", port)).await.unwrap();
    let request = format!("GET /healthz HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n");
    tcp.write_all(request.as_bytes()).await.unwrap();
    let text = read_until_closed(&mut tcp).await;
    assert!(text.starts_with("HTTP/1.1 400 Bad Request\r\n"), "{text}");
    let lower = text.to_ascii_lowercase();
    assert!(lower.contains("\r\nconnection: close\r\n"), "{text}");
    assert!(
        text.contains("speaks HTTPS") && text.contains(&format!("https://127.0.0.1:{port}/")),
        "{text}"
    );

    // The same through an HTTP client and a WebSocket client that were given http:// and
    // ws:// URLs.
    let plain = format!("http://127.0.0.1:{port}");
    let res = reqwest::Client::new()
        .get(format!("{plain}/v1/base-persons"))
        .send()
        .await
        .unwrap();
    assert_eq!(res.status(), 400);
    assert!(res.text().await.unwrap().contains("https://"));
    match tokio_tungstenite::connect_async(format!(
        "ws://127.0.0.1:{port}/v1/calibrations/x/stream"
    ))
    .await
    {
        Err(tokio_tungstenite::tungstenite::Error::Http(res)) => assert_eq!(res.status(), 400),
        other => panic!("expected a 400 refusal, got {other:?}"),
    }

    // Bytes that are neither HTTP nor TLS, and a client that sends nothing: closed, not
    // kept.
    let mut tcp = TcpStream::connect(("127.0.0.1", port)).await.unwrap();
    tcp.write_all(&[0, 1, 2, 3, b'\r', b'\n', b'\r', b'\n'])
        .await
        .unwrap();
    read_until_closed(&mut tcp).await;
    let mut tcp = TcpStream::connect(("127.0.0.1", port)).await.unwrap();
    assert_eq!(read_until_closed(&mut tcp).await, "");

    // And the server goes on serving HTTPS.
    assert_eq!(server.get("/healthz").send().await.unwrap().status(), 200);
}

#[tokio::test]
async fn a_new_certificate_is_taken_by_new_connections_while_open_streams_go_on() {
    let ca = Ca::new();
    let first = ca.leaf("first");
    let files = Files::new(&first);
    let Some(server) = tls_server(&ca, &files, &["--no-default-profiles"]) else {
        return;
    };
    let id = fixed_calibration(&server, 17.0).await.0;
    let mut ws = connect_wss(&server, &ca, &id).await;
    exchange(&mut ws, 0..10).await;
    assert_eq!(
        handshake(&server, ca.client(&[])).await.unwrap().0,
        first.der
    );

    // The files change: the server looks at them every couple of seconds.
    let second = ca.leaf("second");
    files.replace(&second, None);
    presents(&server, &ca, &second.der, "second").await;
    assert!(metric(&server, BY_FILES).await >= 1.0);
    assert_eq!(metric(&server, BY_SIGNAL).await, 0.0);
    exchange(&mut ws, 10..20).await;
    let mut ws2 = connect_wss(&server, &ca, &id).await;
    exchange(&mut ws2, 0..5).await;
    assert_eq!(
        ca.http()
            .get(server.http("/healthz"))
            .send()
            .await
            .unwrap()
            .status(),
        200
    );

    // SIGHUP: the third pair has the second's lengths and modification times, so
    // looking at the files finds no change; the signal reloads it, and is counted as
    // the trigger.
    let third = ca.leaf("third");
    files.replace(&third, Some(files.mtimes()));
    unsafe {
        libc::kill(server.pid() as i32, libc::SIGHUP);
    }
    let deadline = tokio::time::Instant::now() + RELOAD_WAIT;
    while metric(&server, BY_SIGNAL).await < 1.0 {
        assert!(
            tokio::time::Instant::now() < deadline,
            "no reload on SIGHUP within {RELOAD_WAIT:?}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    presents(&server, &ca, &third.der, "third").await;
    exchange(&mut ws, 20..30).await;
    exchange(&mut ws2, 5..10).await;
    assert_eq!(metric(&server, FAILED_BY_SIGNAL).await, 0.0);
}

#[tokio::test]
async fn a_pair_that_fails_to_load_leaves_the_one_in_use() {
    let ca = Ca::new();
    let first = ca.leaf("first");
    let files = Files::new(&first);
    let Some(server) = tls_server(&ca, &files, &["--no-default-profiles"]) else {
        return;
    };
    let id = fixed_calibration(&server, 17.0).await.0;
    let mut ws = connect_wss(&server, &ca, &id).await;
    exchange(&mut ws, 0..5).await;
    assert_eq!(metric(&server, FAILED_BY_FILES).await, 0.0);

    // A key that is not the certificate's: the server notices the change and fails.
    let stranger = ca.leaf("stranger");
    std::fs::write(&files.key, padded(&stranger.key, KEY_FILE_SIZE + 1)).unwrap();
    let deadline = tokio::time::Instant::now() + RELOAD_WAIT;
    while metric(&server, FAILED_BY_FILES).await < 1.0 {
        assert!(
            tokio::time::Instant::now() < deadline,
            "no failed reload counted within {RELOAD_WAIT:?}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    // And on SIGHUP, the same.
    unsafe {
        libc::kill(server.pid() as i32, libc::SIGHUP);
    }
    while metric(&server, FAILED_BY_SIGNAL).await < 1.0 {
        assert!(
            tokio::time::Instant::now() < deadline,
            "no failed reload on SIGHUP counted within {RELOAD_WAIT:?}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert_eq!(metric(&server, BY_FILES).await, 0.0);
    assert_eq!(metric(&server, BY_SIGNAL).await, 0.0);
    assert_eq!(
        handshake(&server, ca.client(&[])).await.unwrap().0,
        first.der
    );
    exchange(&mut ws, 5..10).await;

    // The pair made whole again is taken.
    let second = ca.leaf("second");
    files.replace(&second, None);
    presents(&server, &ca, &second.der, "second").await;
    exchange(&mut ws, 10..15).await;
}

#[test]
fn tls_settings_that_cannot_work_stop_the_start_naming_what_is_wrong() {
    use crate::startup::refused_start;
    let ca = Ca::new();
    let files = Files::new(&ca.leaf("first"));
    let dir = files.dir.path();
    let (cert, key) = (
        files.cert.display().to_string(),
        files.key.display().to_string(),
    );
    let db = format!("sqlite://{}", dir.join("x.db").display());
    let base = ["--addr", "127.0.0.1:0", "--database-url", &db];
    let run = |extra: &[&str]| {
        let args: Vec<&str> = base.iter().chain(extra).copied().collect();
        refused_start(dir, &args)
    };

    let e = run(&["--tls-cert", &cert]);
    assert!(
        e.contains("--tls-cert (HANDFIT_TLS_CERT) is set but --tls-key (HANDFIT_TLS_KEY) is not"),
        "{e}"
    );
    let e = run(&["--tls-key", &key]);
    assert!(
        e.contains("--tls-key (HANDFIT_TLS_KEY) is set but --tls-cert (HANDFIT_TLS_CERT) is not"),
        "{e}"
    );
    let missing = dir.join("missing.pem").display().to_string();
    let e = run(&["--tls-cert", &missing, "--tls-key", &key]);
    assert!(
        e.contains(&format!("cannot read the TLS certificate file {missing}")),
        "{e}"
    );
    let e = run(&["--tls-cert", &cert, "--tls-key", &cert]);
    assert!(
        e.contains(&format!("the TLS key file {cert} holds no private key")),
        "{e}"
    );
    let e = run(&["--tls-cert", &key, "--tls-key", &key]);
    assert!(
        e.contains(&format!(
            "the TLS certificate file {key} holds no certificate"
        )),
        "{e}"
    );
    // Nothing was opened on the way.
    assert!(!dir.join("x.db").exists());
}

/// `handfit replay` (the tools' client: REST and stream) against the TLS server: it
/// needs `--ca-file` to trust the server, and works with it.
#[cfg(feature = "tools")]
#[test]
fn replay_streams_over_wss_with_a_ca_file() {
    let ca = Ca::new();
    let files = Files::new(&ca.leaf("first"));
    let ca_file = files.dir.path().join("ca.pem");
    std::fs::write(&ca_file, &ca.pem).unwrap();
    // With the bundled base persons, which a simulated user's calibration needs.
    let Some(server) = tls_server(&ca, &files, &[]) else {
        return;
    };
    let replay = |extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_handfit"))
            .args(["replay", "--simulate", "--trials", "1", "--quiet"])
            .args(["--url", &server.url.replacen("https", "wss", 1)])
            .args(extra)
            .env_remove("HANDFIT_CLIENT_TOKEN")
            .env_remove("HANDFIT_CA_FILE")
            .output()
            .unwrap()
    };
    let out = replay(&[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("UnknownIssuer"), "{stderr}");

    let out = replay(&["--ca-file", ca_file.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains(" frames streamed to calibration "),
        "{stderr}"
    );
    assert!(stderr.contains("deleted calibration"), "{stderr}");
}
