//! The server: the router assembled from the REST table, the streaming route and the fallbacks
//! ([`router`]), and the builder that takes a bound listener and a shutdown future
//! ([`Server`]), so tests can bind port 0.
//!
//! The connection loop is hyper's own (not `axum::serve`) so that it can have a timer,
//! a header read timeout and a bound on the head's size: a client that sends half a
//! request head and stalls is closed after `Config::header_read_timeout`, one whose head
//! passes `defaults::HEADER_LIMIT` is answered 431. Bodies are bounded by the body guard
//! (`crate::http::body`): deadline, minimum rate, bytes in flight.
//!
//! With TLS ([`Server::with_tls`]) each accepted connection's first byte and handshake
//! happen in its own task, within the same header read timeout, so a slow or silent
//! client never holds up accepting ([`crate::tls::TlsPort`]).
use crate::config::Config;
use crate::state::{AppState, ServeError};
use crate::tls::TlsServer;
use axum::Router;
use axum::extract::{ConnectInfo, DefaultBodyLimit, Request};
use axum::http::Method;
use hyper_util::rt::{TokioIo, TokioTimer};
use std::future::Future;
use std::net::SocketAddr;
use std::time::Duration;
use tokio::net::TcpListener;
use tower::ServiceExt;

/// How long shutdown waits for live sessions to close, then for open HTTP connections
/// to finish their requests, then for session records to be written (together under
/// the 10 s a supervisor usually allows).
const SESSION_DRAIN: Duration = Duration::from_secs(4);
const CONNECTION_DRAIN: Duration = Duration::from_secs(3);
const RECORD_DRAIN: Duration = Duration::from_secs(2);

/// The server, opened and ready to serve.
pub struct Server {
    state: AppState,
    tls: Option<TlsServer>,
}

impl Server {
    /// Opens the state (database, bundled profiles) for `config`.
    pub async fn open(config: Config) -> Result<Server, ServeError> {
        Ok(Server {
            state: AppState::open(config).await?,
            tls: None,
        })
    }

    /// Serves HTTPS and `wss://` with `tls` instead of plain HTTP.
    pub fn with_tls(self, tls: TlsServer) -> Server {
        Server {
            tls: Some(tls),
            ..self
        }
    }

    pub fn state(&self) -> &AppState {
        &self.state
    }

    /// Serves on `listener` until `shutdown` resolves (see [`run`]).
    pub async fn serve(
        self,
        listener: TcpListener,
        shutdown: impl Future<Output = ()> + Send + 'static,
    ) {
        serve_on(self.state, listener, self.tls, shutdown).await
    }
}

/// Every `(method, path)` the server answers, in axum's `{param}` path syntax (the
/// OpenAPI check compares it with `openapi.yaml`).
pub fn route_list() -> Vec<(Method, &'static str)> {
    let mut list = crate::http::route_list();
    list.push((Method::GET, crate::ws::STREAM_PATH));
    list.extend(crate::admin::route_list());
    list
}

/// The whole router: REST table, streaming route, fallbacks and layers.
pub fn router(state: AppState) -> Router {
    let config = state.config.clone();
    let router = crate::http::routes()
        .merge(crate::ws::routes())
        .merge(crate::admin::routes())
        .fallback(crate::http::no_route)
        .layer(DefaultBodyLimit::disable())
        .layer(tower_http::limit::RequestBodyLimitLayer::new(
            config.body_limit,
        ))
        .layer(axum::middleware::from_fn_with_state(
            state.bodies.clone(),
            crate::http::body::guard_bodies,
        ))
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            crate::http::problem_responses,
        ))
        .layer(axum::Extension(crate::http::extract::BodyLimit(
            config.body_limit,
        )));
    let router = match crate::http::cors(&config.allowed_origins) {
        Some(cors) => router.layer(cors),
        None => router,
    };
    router
        .layer(
            tower_http::trace::TraceLayer::new_for_http()
                .make_span_with(|req: &Request| {
                    // The path only: a query may carry a token or a ticket. The health
                    // and metrics routes, polled every second by balancers and
                    // scrapers, are logged at debug level only.
                    let (method, path) = (req.method(), req.uri().path());
                    if matches!(path, "/healthz" | "/readyz" | "/metrics") {
                        tracing::debug_span!("request", %method, %path)
                    } else {
                        tracing::info_span!("request", %method, %path)
                    }
                })
                .on_request(())
                .on_response(
                    |res: &axum::http::Response<axum::body::Body>,
                     latency: Duration,
                     span: &tracing::Span| {
                        // A disabled span is a debug one under an info filter.
                        if !span.is_disabled() {
                            let _guard = span.enter();
                            tracing::info!(
                                status = res.status().as_u16(),
                                latency_us = u64::try_from(latency.as_micros()).unwrap_or(u64::MAX),
                                "answered"
                            );
                        }
                    },
                )
                .on_failure(()),
        )
        .with_state(state)
}

/// Serves `state` on `listener` until `shutdown` resolves, then: stops accepting, asks
/// every live session to close (close frame 1001) and waits for them, lets open
/// connections finish the request in hand, and closes the database.
pub async fn run(
    state: AppState,
    listener: TcpListener,
    shutdown: impl Future<Output = ()> + Send + 'static,
) {
    serve_on(state, listener, None, shutdown).await
}

/// [`run`], over TLS when `tls` is given: then its certificate is reloaded on SIGHUP
/// and when its files change ([`TlsServer::watch`]) for as long as this serves.
pub async fn serve_on(
    state: AppState,
    listener: TcpListener,
    tls: Option<TlsServer>,
    shutdown: impl Future<Output = ()> + Send + 'static,
) {
    let router = router(state.clone());
    let mut http = hyper::server::conn::http1::Builder::new();
    http.timer(TokioTimer::new())
        .header_read_timeout(state.config.header_read_timeout)
        .max_header_size(crate::config::defaults::HEADER_LIMIT)
        .keep_alive(true);
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let connections = tokio_util::task::TaskTracker::new();
    let (tls, watcher) = match tls {
        Some(tls) => {
            let port = tls.port(state.config.header_read_timeout);
            let watcher = tokio::spawn(tls.watch(state.metrics.clone()));
            (Some(port), Some(watcher))
        }
        None => (None, None),
    };
    tokio::pin!(shutdown);
    loop {
        let (stream, peer) = tokio::select! {
            () = &mut shutdown => break,
            accepted = listener.accept() => match accepted {
                Ok(pair) => pair,
                Err(e) => {
                    // Out of file descriptors and the like: wait a little rather than spin.
                    tracing::warn!(error = %e, "accept failed");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
        };
        // Streamed frames are small and latency matters more than packet count.
        let _ = stream.set_nodelay(true);
        let service = router.clone().map_request(
            move |mut req: axum::http::Request<hyper::body::Incoming>| {
                req.extensions_mut().insert(ConnectInfo(peer));
                req
            },
        );
        let service = hyper_util::service::TowerToHyperService::new(service);
        let stop = stop_rx.clone();
        match &tls {
            None => {
                let conn = http
                    .serve_connection(TokioIo::new(stream), service)
                    .with_upgrades();
                connections.spawn(drive(conn, peer, stop));
            }
            Some(port) => {
                let (port, http) = (port.clone(), http.clone());
                connections.spawn(async move {
                    let mut stopped = stop.clone();
                    // A handshake under way when the server stops is dropped.
                    let stream = tokio::select! {
                        s = port.accept(stream, peer) => s,
                        _ = stopped.wait_for(|s| *s) => None,
                    };
                    if let Some(stream) = stream {
                        let conn = http
                            .serve_connection(TokioIo::new(stream), service)
                            .with_upgrades();
                        drive(conn, peer, stop).await;
                    }
                });
            }
        }
    }
    drop(listener);
    if let Some(watcher) = watcher {
        watcher.abort();
    }
    tracing::info!("shutting down: closing live sessions");
    let sessions = &state.service.sessions;
    sessions.shutdown();
    if tokio::time::timeout(SESSION_DRAIN, sessions.closed())
        .await
        .is_err()
    {
        tracing::warn!("some sessions did not close in time");
    }
    stop_tx.send_replace(true);
    connections.close();
    if tokio::time::timeout(CONNECTION_DRAIN, connections.wait())
        .await
        .is_err()
    {
        tracing::warn!("some connections did not finish in time");
    }
    state.service.recorder.drain(RECORD_DRAIN).await;
    if tokio::time::timeout(Duration::from_secs(2), state.service.store.close())
        .await
        .is_err()
    {
        tracing::warn!("the database did not close in time");
    }
    tracing::info!("stopped");
}

/// Serves one connection until it ends, or until `stop` turns true: then lets it finish
/// the request in hand.
async fn drive<I, S, B>(
    conn: hyper::server::conn::http1::UpgradeableConnection<I, S>,
    peer: SocketAddr,
    mut stop: tokio::sync::watch::Receiver<bool>,
) where
    S: hyper::service::HttpService<hyper::body::Incoming, ResBody = B>,
    S::Error: Into<Box<dyn std::error::Error + Send + Sync>>,
    I: hyper::rt::Read + hyper::rt::Write + Unpin + Send + 'static,
    B: hyper::body::Body + 'static,
    B::Error: Into<Box<dyn std::error::Error + Send + Sync>>,
{
    tokio::pin!(conn);
    tokio::select! {
        result = conn.as_mut() => {
            if let Err(e) = result {
                tracing::debug!(%peer, error = %e, "connection ended with an error");
            }
        }
        () = async { let _ = stop.wait_for(|s| *s).await; } => {
            conn.as_mut().graceful_shutdown();
            let _ = conn.await;
        }
    }
}

/// Resolves on SIGINT or SIGTERM. The handlers are installed when this is called (not
/// when first polled), so a signal that arrives right after start is not missed.
pub fn shutdown_signal() -> impl Future<Output = ()> + Send + 'static {
    #[cfg(unix)]
    let streams = {
        use tokio::signal::unix::{SignalKind, signal};
        (
            signal(SignalKind::interrupt()).ok(),
            signal(SignalKind::terminate()).ok(),
        )
    };
    async move {
        #[cfg(unix)]
        {
            let (mut int, mut term) = streams;
            let int = async {
                match int.as_mut() {
                    Some(s) => {
                        s.recv().await;
                    }
                    None => std::future::pending::<()>().await,
                }
            };
            let term = async {
                match term.as_mut() {
                    Some(s) => {
                        s.recv().await;
                    }
                    None => std::future::pending::<()>().await,
                }
            };
            tokio::select! {
                () = int => {},
                () = term => {},
            }
        }
        #[cfg(not(unix))]
        {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
}

/// The line `handfit serve` prints once bound, which tools and tests read to learn the
/// port it got for `--addr 127.0.0.1:0`: `handfit listening on http://ADDR`, or
/// `https://ADDR` when it serves TLS.
pub fn listening_line(addr: SocketAddr, https: bool) -> String {
    let scheme = if https { "https" } else { "http" };
    format!("handfit listening on {scheme}://{addr}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::body::Body;
    use axum::http::header;
    use tower::ServiceExt;

    async fn app() -> (Router, tempfile::TempDir) {
        let (state, dir) = AppState::scratch().await;
        (router(state), dir)
    }

    async fn get(app: &Router, uri: &str) -> (u16, String) {
        let req = Request::get(uri)
            .header(header::AUTHORIZATION, "Bearer adm")
            .body(Body::empty())
            .unwrap();
        let res = app.clone().oneshot(req).await.unwrap();
        let status = res.status().as_u16();
        let body = axum::body::to_bytes(res.into_body(), 1 << 20)
            .await
            .unwrap();
        (status, String::from_utf8_lossy(&body).into_owned())
    }

    #[tokio::test]
    async fn unknown_query_parameters_are_refused_on_every_route() {
        let (app, _dir) = app().await;
        for uri in [
            "/healthz?x=1",
            "/v1/base-persons?x=1",
            "/v1/base-persons/abc?verbose",
            "/v1/hand-size-model?a=1&b=2",
            "/v1/calibrations/abc?x=1",
            "/v1/calibrations?user=u&x=1",
            "/v1/sessions?x=1",
            "/v1/base-persons/a/covariance-test/b?beta=0.1",
        ] {
            let (status, body) = get(&app, uri).await;
            assert_eq!(status, 400, "{uri}: {body}");
            assert!(body.contains("\"code\":\"invalid_input\""), "{uri}: {body}");
        }
        let (_, body) = get(&app, "/v1/base-persons?token=secret&x").await;
        assert!(
            body.contains("`token`, `x`") && !body.contains("secret"),
            "names the parameters, not their values: {body}"
        );
        for uri in [
            "/v1/base-persons",
            "/v1/base-persons?",
            "/v1/calibrations?user=u&limit=5",
            "/v1/sessions?limit=5",
        ] {
            let (status, body) = get(&app, uri).await;
            assert_eq!(status, 200, "{uri}: {body}");
        }
    }

    /// Client input is repeated in details only in short pieces, whoever wrote the
    /// detail (here the JSON parser, quoting an unknown field and a string value).
    #[tokio::test]
    async fn huge_input_is_not_echoed_whole() {
        let (app, _dir) = app().await;
        let long = "x".repeat(5000);
        for body in [
            format!(r#"{{"recording": {{"{long}": 1}}}}"#),
            format!(r#"{{"recording": {{"name": 5, "hand_size_cm": "{long}"}}}}"#),
            format!(r#"{{"user": "{long}", "fist": 3}}"#),
        ] {
            for uri in ["/v1/base-persons", "/v1/calibrations"] {
                let req = Request::post(uri)
                    .header(header::AUTHORIZATION, "Bearer adm")
                    .header(header::CONTENT_TYPE, "application/json")
                    .body(Body::from(body.clone()))
                    .unwrap();
                let res = app.clone().oneshot(req).await.unwrap();
                assert_eq!(res.status(), 400);
                let bytes = axum::body::to_bytes(res.into_body(), 1 << 20)
                    .await
                    .unwrap();
                let text = String::from_utf8_lossy(&bytes);
                assert!(text.len() < 1000, "{uri}: {} bytes: {text}", text.len());
                assert!(!text.contains(&"x".repeat(65)), "{uri}: {text}");
            }
        }
        let (status, body) = get(&app, &format!("/v1/calibrations/{long}")).await;
        assert_eq!(status, 404);
        assert!(body.len() < 400 && body.contains('…'), "{body}");
    }

    /// Tools and tests read the port, and now the scheme, from this line.
    #[test]
    fn the_listening_line_names_the_scheme() {
        let addr: SocketAddr = "127.0.0.1:8443".parse().unwrap();
        assert_eq!(
            listening_line(addr, false),
            "handfit listening on http://127.0.0.1:8443"
        );
        assert_eq!(
            listening_line(addr, true),
            "handfit listening on https://127.0.0.1:8443"
        );
    }

    /// The error responses `openapi.yaml` lists for each operation cover what every
    /// route of that kind can answer, and name components that exist.
    #[test]
    fn the_spec_lists_the_errors_each_operation_can_answer() {
        let spec: serde_yaml_ng::Value =
            serde_yaml_ng::from_str(include_str!("../openapi.yaml")).unwrap();
        let components = &spec["components"]["responses"];
        let mut checked = 0;
        for (method, path) in route_list() {
            let op = &spec["paths"][path][method.as_str().to_ascii_lowercase().as_str()];
            let responses = op["responses"].as_mapping().expect(path);
            let listed: Vec<&str> = responses.keys().filter_map(|k| k.as_str()).collect();
            let mut need = vec!["400"]; // unknown query parameters, on every route
            let security = format!("{:?}", op["security"]);
            if security.contains("admin") || security.contains("client") {
                need.extend(["401", "403"]);
            }
            if !op["requestBody"].is_null() {
                need.extend(["408", "413", "415", "503"]);
            }
            for code in need {
                assert!(
                    listed.contains(&code),
                    "{method} {path} does not list {code}"
                );
            }
            for (code, r) in responses {
                if let Some(target) = r["$ref"].as_str() {
                    let name = target.trim_start_matches("#/components/responses/");
                    assert!(
                        !components[name].is_null(),
                        "{method} {path} {code:?}: no component {name}"
                    );
                }
            }
            checked += 1;
        }
        assert!(checked >= 17, "{checked}");
    }
}
