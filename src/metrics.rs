//! Prometheus metrics: sessions open, frames estimated, estimate latency, errors by code.
//! (Skeleton: the server work fills this in; the names below are the contract.)

pub struct Metrics {}

impl Metrics {
    pub fn session_opened(&self) {}
    pub fn session_closed(&self) {}
    /// One frame estimated, with the time the estimation took.
    pub fn frame_estimated(&self, _latency: std::time::Duration) {}
    /// One error answered, by its stable code (`invalid_input`, ...).
    pub fn error(&self, _code: &str) {}
}
