//! The streaming protocol over WebSocket: typed messages, the per-session state
//! machine (no socket in it) and the socket loop that drives it.
//! (Skeleton: the streaming work fills this in; the names below are the contract.)

/// Live sessions: counts upgraded sockets against `max_sessions`, lists them, and
/// closes them all with a close frame at shutdown.
#[derive(Clone)]
pub struct Sessions {}

#[derive(Debug, Clone, serde::Serialize)]
pub struct LiveSession {
    pub id: String,
    pub calibration_id: String,
    pub started_at: String,
    pub frames: u64,
    pub errors: u64,
}

impl Sessions {
    pub fn new(_max_sessions: usize) -> Sessions {
        Sessions {}
    }
    pub fn live(&self) -> Vec<LiveSession> {
        Vec::new()
    }
    /// Asks every live session to close with 1001 (going away).
    pub fn shutdown(&self) {}
    /// Resolves when no session is live.
    pub async fn closed(&self) {}
}

/// The streaming routes (`GET /v1/calibrations/{id}/stream`), merged into the server's
/// router by the http layer.
pub fn routes() -> axum::Router<crate::app::AppState> {
    axum::Router::new()
}
