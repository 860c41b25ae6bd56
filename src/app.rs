//! State shared by every route and session, and the server builder: it takes a bound
//! listener and a shutdown future, so tests can bind port 0.
//!
//! The connection loop is hyper's own (not `axum::serve`) so that it can have a timer
//! and a header read timeout: a client that sends half a request head and stalls is
//! closed after `Config::header_read_timeout`.
use crate::config::Config;
use crate::estimation::BasePerson;
use axum::extract::ConnectInfo;
use hyper_util::rt::{TokioIo, TokioTimer};
use std::future::Future;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;
use tokio::net::TcpListener;
use tower::ServiceExt;

/// How long shutdown waits for live sessions to close, then for open HTTP connections
/// to finish their requests (together under the 10 s a supervisor usually allows).
const SESSION_DRAIN: Duration = Duration::from_secs(4);
const CONNECTION_DRAIN: Duration = Duration::from_secs(4);

/// Passed once to the router; cheap to clone.
#[derive(Clone)]
pub struct AppState {
    pub config: Arc<Config>,
    pub store: crate::store::Store,
    pub metrics: Arc<crate::metrics::Metrics>,
    /// Prepared models by calibration id, shared between sessions.
    pub models: crate::store::ModelCache,
    /// Live WebSocket sessions: counting, listing, closing at shutdown.
    pub sessions: crate::ws::Sessions,
}

/// Why the server could not start or run.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error(transparent)]
    Store(#[from] crate::store::StoreError),
    #[error("bundled profile {file} cannot be loaded: {detail}")]
    Profile { file: PathBuf, detail: String },
    #[error("cannot read the listener's address")]
    Io(#[from] std::io::Error),
}

impl AppState {
    /// Opens the database and, when it has never held a base person and the
    /// configuration says so, loads the bundled profiles.
    pub async fn open(config: Config) -> Result<AppState, ServeError> {
        let store = crate::store::Store::open(&config.database_url).await?;
        let state = AppState {
            sessions: crate::ws::Sessions::new(config.max_sessions),
            config: Arc::new(config),
            store,
            metrics: Arc::new(crate::metrics::Metrics::new()),
            models: crate::store::ModelCache::default(),
        };
        if state.config.load_default_profiles {
            load_default_profiles(&state).await?;
        }
        Ok(state)
    }
}

/// Reads `*.profile.json` of the profiles folder (each a fitted `BasePerson`) into a
/// database that has never held a base person, all in one transaction that also marks
/// it as having held some: they are loaded once, into a new database, and an admin who
/// deletes them all does not get them back at the next start (migration 0002). A
/// missing folder is only a warning, and leaves the database unmarked: the server
/// works without base persons until an admin uploads some.
async fn load_default_profiles(state: &AppState) -> Result<(), ServeError> {
    if state.store.has_held_base_persons().await? {
        return Ok(());
    }
    let dir = &state.config.profiles_dir;
    let files = match profile_files(dir) {
        Ok(f) => f,
        Err(e) => {
            tracing::warn!(dir = %dir.display(), error = %e, "no bundled profiles loaded: cannot read the profiles folder");
            return Ok(());
        }
    };
    if files.is_empty() {
        tracing::warn!(dir = %dir.display(), "no bundled profiles loaded: no *.profile.json in the profiles folder");
        return Ok(());
    }
    let mut items = Vec::with_capacity(files.len());
    for file in files {
        let profile_err = |detail: String| ServeError::Profile {
            file: file.clone(),
            detail,
        };
        let text = std::fs::read_to_string(&file).map_err(|e| profile_err(e.to_string()))?;
        let profile: BasePerson = serde_json::from_str(&text)
            .map_err(|e| profile_err(crate::http::extract::json_error_detail(&e)))?;
        crate::http::validate_profile(&profile).map_err(|e| profile_err(e.detail().to_string()))?;
        items.push((profile, None));
    }
    if let Some(rows) = state.store.insert_default_base_persons(&items).await? {
        tracing::info!(count = rows.len(), dir = %dir.display(), "loaded the bundled base persons into the new database");
    }
    Ok(())
}

fn profile_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.ends_with(".profile.json"))
        })
        .collect();
    files.sort();
    Ok(files)
}

/// Opens the state and serves until `shutdown` resolves.
pub async fn serve(
    config: Config,
    listener: TcpListener,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> Result<(), ServeError> {
    let state = AppState::open(config).await?;
    run(state, listener, shutdown).await
}

/// Serves `state` on `listener` until `shutdown` resolves, then: stops accepting, asks
/// every live session to close (close frame 1001) and waits for them, lets open
/// connections finish the request in hand, and closes the database.
pub async fn run(
    state: AppState,
    listener: TcpListener,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> Result<(), ServeError> {
    let router = crate::http::router(state.clone());
    let mut http = hyper::server::conn::http1::Builder::new();
    http.timer(TokioTimer::new())
        .header_read_timeout(state.config.header_read_timeout)
        .keep_alive(true);
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let connections = tokio_util::task::TaskTracker::new();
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
        let conn = http
            .serve_connection(TokioIo::new(stream), service)
            .with_upgrades();
        let mut stop = stop_rx.clone();
        connections.spawn(async move {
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
        });
    }
    drop(listener);
    tracing::info!("shutting down: closing live sessions");
    state.sessions.shutdown();
    if tokio::time::timeout(SESSION_DRAIN, state.sessions.closed())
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
    if tokio::time::timeout(Duration::from_secs(2), state.store.close())
        .await
        .is_err()
    {
        tracing::warn!("the database did not close in time");
    }
    tracing::info!("stopped");
    Ok(())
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

/// The address to print and connect to (`listener.local_addr()` after binding port 0).
pub fn listening_line(addr: SocketAddr) -> String {
    format!("handfit listening on http://{addr}")
}
