//! State shared by every route and session, and the server builder: it takes a bound
//! listener and a shutdown future, so tests can bind port 0.
use crate::config::Config;
use std::sync::Arc;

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
