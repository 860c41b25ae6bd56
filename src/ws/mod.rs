//! The streaming protocol over WebSocket: typed messages ([`protocol`]), the
//! per-session state machine with no socket in it ([`session`]) and the socket loop that
//! drives it ([`socket`]), plus [`Sessions`], the registry of live sessions.
//!
//! `GET /v1/calibrations/{id}/stream` upgrades to a WebSocket after these checks, in
//! this order, each refused with problem+json before any upgrade: the query holds
//! nothing but `token` (400); client token (`Authorization: Bearer` or `?token=`) when
//! client tokens are set (401/403); the `Origin` header, when present, must be one of
//! `--allowed-origins` (403; a request without `Origin` is not from a browser and is
//! allowed); the calibration must exist (404); fewer than `--max-sessions` sessions may
//! be live (503 `too_many_sessions`, also while the server shuts down); the request
//! must be a WebSocket upgrade (400).
//!
//! Close codes a session ends with (recorded in `GET /v1/sessions`; this table and the
//! one in `openapi.yaml` hold the same rows, a test checks it):
//!
//! | code | when |
//! |------|------|
//! | the client's own | the client closed: the server answers with the client's close code (1000 for a normal close) and records it |
//! | 1001 | the server is shutting down (every live session gets it) |
//! | 1002 | the client broke the WebSocket protocol (e.g. unmasked frames), or closed with a code a close frame may not carry (such as 1005 or 1006) |
//! | 1005 | recorded, not sent: the client's close frame carried no code (it is answered with a close frame without one) |
//! | 1006 | recorded, not sent: the connection ended without a close frame |
//! | 1007 | a text message that is not UTF-8 |
//! | 1008 | policy: silent for twice `--ws-idle-timeout` (it is pinged after one), or not reading its answers (more than `--ws-send-queue` answers waiting) |
//! | 1009 | a message over `--ws-max-message` bytes (64 KiB by default) |
//!
//! Bad frames, binary messages included, never close the session: each gets an error
//! frame. Flow control: the server answers every frame before reading much further, so
//! a client that sends faster than it reads is held back by TCP; when it still does not
//! read, its answers queue in the session up to `--ws-send-queue` and then it is closed
//! with 1008.

pub mod client;
pub mod protocol;
pub mod session;
pub mod socket;

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use tokio_util::sync::CancellationToken;

/// Live sessions: counts upgraded sockets against `max_sessions`, lists them, and
/// closes them all with a close frame at shutdown.
#[derive(Clone)]
pub struct Sessions {
    inner: Arc<Inner>,
}

struct Inner {
    max: usize,
    live: Mutex<HashMap<String, Entry>>,
    /// The number of live sessions, watched by [`Sessions::closed`].
    count: tokio::sync::watch::Sender<usize>,
    shutdown: CancellationToken,
}

struct Entry {
    calibration_id: String,
    started_at: String,
    counters: Arc<Counters>,
}

/// Counters a session updates as it goes, read by [`Sessions::live`].
#[derive(Default)]
pub struct Counters {
    pub frames: AtomicU64,
    pub errors: AtomicU64,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct LiveSession {
    pub id: String,
    pub calibration_id: String,
    pub started_at: String,
    pub frames: u64,
    pub errors: u64,
}

/// Why a new session was not admitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refused {
    /// `max_sessions` are live.
    Full { max: usize },
    /// The server is shutting down.
    ShuttingDown,
}

/// A place among the live sessions, held by a session until it has been recorded;
/// dropping it frees the place.
pub struct Slot {
    inner: Arc<Inner>,
    pub id: String,
    pub started_at: String,
    pub counters: Arc<Counters>,
}

impl Sessions {
    pub fn new(max_sessions: usize) -> Sessions {
        Sessions {
            inner: Arc::new(Inner {
                max: max_sessions,
                live: Mutex::new(HashMap::new()),
                count: tokio::sync::watch::Sender::new(0),
                shutdown: CancellationToken::new(),
            }),
        }
    }

    /// Takes a place for a new session of `calibration_id`, or says why not.
    pub fn admit(&self, calibration_id: &str) -> Result<Slot, Refused> {
        if self.inner.shutdown.is_cancelled() {
            return Err(Refused::ShuttingDown);
        }
        let mut live = self.inner.live.lock().unwrap_or_else(|p| p.into_inner());
        if live.len() >= self.inner.max {
            return Err(Refused::Full {
                max: self.inner.max,
            });
        }
        let id = uuid::Uuid::new_v4().to_string();
        let started_at = now_rfc3339();
        let counters = Arc::new(Counters::default());
        live.insert(
            id.clone(),
            Entry {
                calibration_id: calibration_id.to_string(),
                started_at: started_at.clone(),
                counters: counters.clone(),
            },
        );
        self.inner.count.send_replace(live.len());
        Ok(Slot {
            inner: self.inner.clone(),
            id,
            started_at,
            counters,
        })
    }

    pub fn live(&self) -> Vec<LiveSession> {
        let live = self.inner.live.lock().unwrap_or_else(|p| p.into_inner());
        let mut out: Vec<LiveSession> = live
            .iter()
            .map(|(id, e)| LiveSession {
                id: id.clone(),
                calibration_id: e.calibration_id.clone(),
                started_at: e.started_at.clone(),
                frames: e.counters.frames.load(Ordering::Relaxed),
                errors: e.counters.errors.load(Ordering::Relaxed),
            })
            .collect();
        out.sort_by(|a, b| a.started_at.cmp(&b.started_at).then(a.id.cmp(&b.id)));
        out
    }

    /// The number of live sessions.
    pub fn count(&self) -> usize {
        *self.inner.count.borrow()
    }

    /// Asks every live session to close with 1001 (going away); new ones are refused.
    pub fn shutdown(&self) {
        self.inner.shutdown.cancel();
    }

    /// Resolves when no session is live (each has sent its close frame and been recorded).
    pub async fn closed(&self) {
        let mut rx = self.inner.count.subscribe();
        // The sender lives in `self`, so waiting cannot fail.
        let _ = rx.wait_for(|n| *n == 0).await;
    }
}

impl Slot {
    pub(crate) fn shutdown_token(&self) -> &CancellationToken {
        &self.inner.shutdown
    }
}

impl Drop for Slot {
    fn drop(&mut self) {
        let mut live = self.inner.live.lock().unwrap_or_else(|p| p.into_inner());
        live.remove(&self.id);
        self.inner.count.send_replace(live.len());
    }
}

pub(crate) fn now_rfc3339() -> String {
    humantime::format_rfc3339_millis(std::time::SystemTime::now()).to_string()
}

/// The streaming routes (`GET /v1/calibrations/{id}/stream`), merged into the server's
/// router by the http layer.
pub fn routes() -> axum::Router<crate::app::AppState> {
    axum::Router::new().route(
        "/v1/calibrations/{id}/stream",
        axum::routing::get(socket::upgrade),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rows of the close-code table in this module's header.
    fn rows_here() -> Vec<String> {
        include_str!("mod.rs")
            .lines()
            .filter_map(|l| l.strip_prefix("//! |"))
            .map(|l| format!("|{l}"))
            .collect()
    }

    #[test]
    fn the_close_code_tables_here_and_in_openapi_agree() {
        let spec: serde_yaml_ng::Value =
            serde_yaml_ng::from_str(include_str!("../../openapi.yaml")).unwrap();
        let text = spec["paths"]["/v1/calibrations/{id}/stream"]["get"]["description"]
            .as_str()
            .unwrap();
        let in_spec: Vec<String> = text
            .lines()
            .map(str::trim)
            .filter(|l| l.starts_with('|'))
            .map(String::from)
            .collect();
        let here = rows_here();
        assert!(here.len() >= 8, "{here:?}");
        assert_eq!(here, in_spec);
        // Every code the socket loop sends is in the table.
        for code in ["1001", "1002", "1007", "1008", "1009"] {
            assert!(
                here.iter().any(|r| r.starts_with(&format!("| {code} |"))),
                "{code}"
            );
        }
    }

    #[tokio::test]
    async fn admits_up_to_max_and_frees_on_drop() {
        let s = Sessions::new(2);
        let a = s.admit("c1").unwrap();
        let b = s.admit("c2").unwrap();
        assert_eq!(s.admit("c3").err(), Some(Refused::Full { max: 2 }));
        assert_eq!(s.count(), 2);
        a.counters.frames.fetch_add(3, Ordering::Relaxed);
        let live = s.live();
        assert_eq!(live.len(), 2);
        assert_eq!(live.iter().find(|l| l.id == a.id).unwrap().frames, 3);
        drop(a);
        assert_eq!(s.count(), 1);
        let c = s.admit("c3").unwrap();
        drop((b, c));
        tokio::time::timeout(std::time::Duration::from_secs(1), s.closed())
            .await
            .expect("closed resolves once every slot is dropped");
    }

    #[tokio::test]
    async fn shutdown_refuses_new_sessions_and_signals_live_ones() {
        let s = Sessions::new(4);
        let a = s.admit("c").unwrap();
        s.shutdown();
        assert!(a.shutdown_token().is_cancelled());
        assert_eq!(s.admit("c").err(), Some(Refused::ShuttingDown));
        let waiter = tokio::spawn({
            let s = s.clone();
            async move { s.closed().await }
        });
        tokio::task::yield_now().await;
        assert!(!waiter.is_finished());
        drop(a);
        tokio::time::timeout(std::time::Duration::from_secs(1), waiter)
            .await
            .unwrap()
            .unwrap();
    }
}
