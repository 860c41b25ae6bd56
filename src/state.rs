//! The state shared by every route and session, passed once to the router
//! ([`AppState`]): the configuration, the service layer (store, rules, live sessions),
//! the metrics and the request-body guard. It lives apart from the router
//! (`crate::app`), so the transports that take it never import what assembles them.
use crate::config::Config;
use crate::metrics::Metrics;
use crate::service::Service;
use crate::service::bundled::BundledError;
use std::sync::Arc;

/// Passed once to the router; cheap to clone.
#[derive(Clone)]
pub struct AppState {
    pub config: Arc<Config>,
    pub service: Service,
    pub metrics: Arc<Metrics>,
    /// Bounds on reading request bodies, and the bytes they hold now.
    pub bodies: crate::http::body::BodyGuard,
}

/// Why the server could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error(transparent)]
    Store(#[from] crate::store::StoreError),
    #[error(transparent)]
    Bundled(#[from] BundledError),
    #[error("cannot read the stored clients")]
    Principals(#[source] crate::service::ServiceError),
}

impl AppState {
    /// Opens the database and, when it has never held a base person, loads the
    /// bundled profiles the configuration names. Starts the session recorder, so it
    /// must run inside a Tokio runtime.
    pub async fn open(config: Config) -> Result<AppState, ServeError> {
        let store = crate::store::Store::open_with_retentions(
            &config.database_url,
            config.session_retention,
            config.audit_retention,
        )
        .await?;
        crate::service::bundled::load(&store, &config.default_profiles).await?;
        let metrics = Arc::new(Metrics::new());
        let service = Service::new(&config, store, metrics.clone());
        // Before the first request: whether stored clients require tokens.
        service
            .access
            .poll()
            .await
            .map_err(ServeError::Principals)?;
        service.watch_revocations();
        Ok(AppState {
            service,
            bodies: crate::http::body::BodyGuard::new(&config),
            config: Arc::new(config),
            metrics,
        })
    }
}

#[cfg(test)]
impl AppState {
    /// A state on a scratch SQLite database without base persons, admin token `adm`,
    /// for the unit tests of the routes; the folder lives as long as the returned guard.
    pub(crate) async fn scratch() -> (AppState, tempfile::TempDir) {
        let dir = tempfile::tempdir().unwrap();
        let url = format!("sqlite://{}", dir.path().join("t.db").display());
        let mut config = Config::new("127.0.0.1:0".parse().unwrap(), url, "adm");
        config.default_profiles = crate::config::DefaultProfiles::None;
        (AppState::open(config).await.unwrap(), dir)
    }
}
