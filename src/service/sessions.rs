//! Streaming sessions as the server keeps them, whatever carries them: the live
//! registry (admission against `--max-sessions`, listing, asking every session to
//! close at shutdown) and the recorder that writes each finished session's record.
//!
//! A session's place is freed the moment it has closed, before its record is written:
//! the write goes to the [`Recorder`]'s bounded queue and a task of its own, so a slow
//! or failing database never holds places nor delays a reconnecting client.
use crate::clock::now_rfc3339;
use crate::store::{Recorded, SessionRecord, Store};
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::mpsc;
use tokio_util::sync::CancellationToken;

/// Live sessions: counts them against `max_sessions`, lists them, and asks them all to
/// close at shutdown.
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
    client: Option<String>,
    token_id: Option<String>,
    ending: Arc<Ending>,
}

/// Close code of a stream whose credential was revoked (its token, or its client).
pub const CLOSE_REVOKED: u16 = 4001;
/// Close code of a stream whose calibration was erased (`DELETE /v1/users/{user}`).
pub const CLOSE_ERASED: u16 = 4004;

/// Asks one session to close with a code of its own (a revocation, an erasure).
#[derive(Default)]
pub struct Ending {
    token: CancellationToken,
    code: std::sync::OnceLock<u16>,
}

impl Ending {
    fn end(&self, code: u16) {
        let _ = self.code.set(code);
        self.token.cancel();
    }

    /// Resolves with the close code once the session is asked to close.
    pub async fn ended(&self) -> u16 {
        self.token.cancelled().await;
        self.code.get().copied().unwrap_or(CLOSE_REVOKED)
    }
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
    #[serde(skip_serializing_if = "Option::is_none")]
    pub client: Option<String>,
}

/// Why a new session was not admitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refused {
    /// `max_sessions` are live.
    Full { max: usize },
    /// The server is shutting down.
    ShuttingDown,
}

/// A place among the live sessions; dropping it frees the place.
pub struct Slot {
    inner: Arc<Inner>,
    pub id: String,
    pub calibration_id: String,
    pub started_at: String,
    pub counters: Arc<Counters>,
    /// The principal that opened it.
    pub client: Option<String>,
    pub ending: Arc<Ending>,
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

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<String, Entry>> {
        // Every update is one insert or remove, so a poisoned map is still consistent.
        self.inner.live.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Takes a place for a new session of `calibration_id` opened by `principal`, or
    /// says why not.
    pub fn admit(
        &self,
        calibration_id: &str,
        principal: &super::auth::Principal,
    ) -> Result<Slot, Refused> {
        if self.inner.shutdown.is_cancelled() {
            return Err(Refused::ShuttingDown);
        }
        let mut live = self.lock();
        if live.len() >= self.inner.max {
            return Err(Refused::Full {
                max: self.inner.max,
            });
        }
        let id = uuid::Uuid::new_v4().to_string();
        let started_at = now_rfc3339();
        let counters = Arc::new(Counters::default());
        let ending = Arc::new(Ending::default());
        live.insert(
            id.clone(),
            Entry {
                calibration_id: calibration_id.to_string(),
                started_at: started_at.clone(),
                counters: counters.clone(),
                client: principal.id.clone(),
                token_id: principal.token_id.clone(),
                ending: ending.clone(),
            },
        );
        self.inner.count.send_replace(live.len());
        Ok(Slot {
            inner: self.inner.clone(),
            id,
            calibration_id: calibration_id.to_string(),
            started_at,
            counters,
            client: principal.id.clone(),
            ending,
        })
    }

    /// Asks the sessions opened with any of these tokens to close (revoked); how many.
    pub fn close_for_tokens(&self, token_ids: &[String]) -> usize {
        self.close_where(CLOSE_REVOKED, |e| {
            e.token_id.as_ref().is_some_and(|t| token_ids.contains(t))
        })
    }

    /// Asks the sessions of these calibrations to close (erased); how many.
    pub fn close_for_calibrations(&self, calibration_ids: &[String]) -> usize {
        self.close_where(CLOSE_ERASED, |e| {
            calibration_ids.contains(&e.calibration_id)
        })
    }

    fn close_where(&self, code: u16, which: impl Fn(&Entry) -> bool) -> usize {
        let live = self.lock();
        let mut n = 0;
        for e in live.values().filter(|e| which(e)) {
            e.ending.end(code);
            n += 1;
        }
        n
    }

    pub fn live(&self) -> Vec<LiveSession> {
        let mut out: Vec<LiveSession> = self
            .lock()
            .iter()
            .map(|(id, e)| LiveSession {
                id: id.clone(),
                calibration_id: e.calibration_id.clone(),
                started_at: e.started_at.clone(),
                frames: e.counters.frames.load(Ordering::Relaxed),
                errors: e.counters.errors.load(Ordering::Relaxed),
                client: e.client.clone(),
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

    /// Cancelled when the server shuts down.
    pub fn shutdown_token(&self) -> &CancellationToken {
        &self.inner.shutdown
    }

    /// Resolves when no session is live.
    pub async fn closed(&self) {
        let mut rx = self.inner.count.subscribe();
        // The sender lives in `self`, so waiting cannot fail.
        let _ = rx.wait_for(|n| *n == 0).await;
    }
}

impl Slot {
    /// Cancelled when the server shuts down.
    pub fn shutdown_token(&self) -> &CancellationToken {
        &self.inner.shutdown
    }

    /// The record of this session as it ends now.
    pub fn record(&self, close_code: u16) -> SessionRecord {
        SessionRecord {
            id: self.id.clone(),
            calibration_id: self.calibration_id.clone(),
            started_at: self.started_at.clone(),
            ended_at: now_rfc3339(),
            frames: self.counters.frames.load(Ordering::Relaxed),
            errors: self.counters.errors.load(Ordering::Relaxed),
            close_code: Some(close_code),
            client: self.client.clone(),
        }
    }
}

impl Drop for Slot {
    fn drop(&mut self) {
        let mut live = self.inner.live.lock().unwrap_or_else(|p| p.into_inner());
        live.remove(&self.id);
        self.inner.count.send_replace(live.len());
    }
}

impl super::Service {
    /// The live sessions and the `limit` most recently finished ones, newest first.
    pub async fn list_sessions(
        &self,
        limit: Option<usize>,
    ) -> Result<(Vec<LiveSession>, Vec<SessionRecord>), super::ServiceError> {
        let limit = super::input::list_limit(limit)?;
        Ok((
            self.sessions.live(),
            self.store.recent_sessions(limit).await?,
        ))
    }
}

/// Records waiting to be written at most; past it a record is dropped and counted.
pub const RECORD_QUEUE: usize = 4096;
/// Longest wait between two tries of a write that failed.
const RETRY_MAX: Duration = Duration::from_secs(5);

/// Writes finished sessions' records from a bounded queue, in a task of its own,
/// retrying those that fail (the database full or locked, say) until they are written.
/// A record that finds the queue full is dropped and counted, never waited for.
#[derive(Clone)]
pub struct Recorder {
    tx: mpsc::Sender<SessionRecord>,
    counts: Arc<RecorderCounts>,
    stop: CancellationToken,
    task: Arc<Mutex<Option<tokio::task::JoinHandle<()>>>>,
}

/// What the recorder has done since start.
#[derive(Default, Debug)]
pub struct RecorderCounts {
    pub written: AtomicU64,
    /// Found the queue full.
    pub dropped: AtomicU64,
    /// Not stored: the session's calibration was deleted or erased before it ended.
    pub discarded: AtomicU64,
    /// Writes that failed and were tried again.
    pub retried: AtomicU64,
    /// Still unwritten when the server stopped.
    pub unwritten_at_stop: AtomicU64,
}

/// Tries of one record once the server is stopping (then it is given up, and counted).
const TRIES_WHEN_STOPPING: u32 = 3;

impl Recorder {
    /// Starts the writer task on the current runtime.
    pub fn start(store: Store) -> Recorder {
        let (tx, rx) = mpsc::channel(RECORD_QUEUE);
        let counts = Arc::new(RecorderCounts::default());
        let stop = CancellationToken::new();
        let task = tokio::spawn(write_records(store, rx, counts.clone(), stop.clone()));
        Recorder {
            tx,
            counts,
            stop,
            task: Arc::new(Mutex::new(Some(task))),
        }
    }

    /// Queues a record; never waits. False (and counted) when the queue is full.
    pub fn record(&self, rec: SessionRecord) -> bool {
        match self.tx.try_send(rec) {
            Ok(()) => true,
            Err(e) => {
                self.counts.dropped.fetch_add(1, Ordering::Relaxed);
                let (mpsc::error::TrySendError::Full(rec) | mpsc::error::TrySendError::Closed(rec)) =
                    e;
                tracing::error!(session = %rec.id, "session record dropped: the record queue is full");
                false
            }
        }
    }

    pub fn counts(&self) -> &RecorderCounts {
        &self.counts
    }

    /// Records queued and not yet written.
    pub fn pending(&self) -> usize {
        RECORD_QUEUE - self.tx.capacity()
    }

    /// Writes what is queued, for at most `within`, then stops the writer. Records
    /// still unwritten are counted and logged.
    pub async fn drain(&self, within: Duration) {
        self.stop.cancel();
        let task = self.task.lock().unwrap_or_else(|p| p.into_inner()).take();
        let Some(mut task) = task else { return };
        if tokio::time::timeout(within, &mut task).await.is_err() {
            task.abort();
            let left = self.pending() as u64;
            self.counts
                .unwritten_at_stop
                .fetch_add(left, Ordering::Relaxed);
            tracing::error!(
                unwritten = left,
                "session records could not all be written before stopping"
            );
        }
    }
}

async fn write_records(
    store: Store,
    mut rx: mpsc::Receiver<SessionRecord>,
    counts: Arc<RecorderCounts>,
    stop: CancellationToken,
) {
    loop {
        // Queued records first; once stopping and the queue is empty, end.
        let rec = tokio::select! {
            biased;
            r = rx.recv() => match r { Some(r) => r, None => return },
            () = stop.cancelled() => return,
        };
        let mut wait = Duration::from_millis(50);
        let mut tries = 0u32;
        loop {
            match store.record_session(&rec).await {
                Ok(Recorded::Stored) => {
                    counts.written.fetch_add(1, Ordering::Relaxed);
                    break;
                }
                Ok(Recorded::CalibrationGone) => {
                    counts.discarded.fetch_add(1, Ordering::Relaxed);
                    break;
                }
                Err(e) => {
                    tries += 1;
                    tracing::warn!(session = %rec.id, error = %crate::error_chain::chain(&e), "could not record the session; trying again");
                    if stop.is_cancelled() && tries >= TRIES_WHEN_STOPPING {
                        counts.unwritten_at_stop.fetch_add(1, Ordering::Relaxed);
                        tracing::error!(session = %rec.id, "session record given up: the server is stopping");
                        break;
                    }
                    counts.retried.fetch_add(1, Ordering::Relaxed);
                    tokio::time::sleep(wait).await;
                    wait = (wait * 2).min(RETRY_MAX);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn anon() -> crate::service::auth::Principal {
        crate::service::auth::Principal::anonymous()
    }

    #[tokio::test]
    async fn revoked_tokens_and_erased_calibrations_end_their_sessions() {
        let s = Sessions::new(4);
        let with_token = crate::service::auth::Principal {
            token_id: Some("t1".into()),
            id: Some("a".into()),
            ..anon()
        };
        let a = s.admit("c1", &with_token).unwrap();
        let b = s.admit("c2", &anon()).unwrap();
        assert_eq!(s.close_for_tokens(&["t2".into()]), 0);
        assert_eq!(s.close_for_tokens(&["t1".into()]), 1);
        assert_eq!(a.ending.ended().await, CLOSE_REVOKED);
        assert_eq!(a.record(CLOSE_REVOKED).client.as_deref(), Some("a"));
        assert_eq!(s.close_for_calibrations(&["c2".into()]), 1);
        assert_eq!(b.ending.ended().await, CLOSE_ERASED);
    }

    #[tokio::test]
    async fn admits_up_to_max_and_frees_on_drop() {
        let s = Sessions::new(2);
        let a = s.admit("c1", &anon()).unwrap();
        let b = s.admit("c2", &anon()).unwrap();
        assert_eq!(s.admit("c3", &anon()).err(), Some(Refused::Full { max: 2 }));
        assert_eq!(s.count(), 2);
        a.counters.frames.fetch_add(3, Ordering::Relaxed);
        let live = s.live();
        assert_eq!(live.len(), 2);
        assert_eq!(live.iter().find(|l| l.id == a.id).unwrap().frames, 3);
        let rec = a.record(1000);
        assert_eq!((rec.frames, rec.close_code), (3, Some(1000)));
        drop(a);
        assert_eq!(s.count(), 1);
        let c = s.admit("c3", &anon()).unwrap();
        drop((b, c));
        tokio::time::timeout(Duration::from_secs(1), s.closed())
            .await
            .expect("closed resolves once every slot is dropped");
    }

    #[tokio::test]
    async fn shutdown_refuses_new_sessions_and_signals_live_ones() {
        let s = Sessions::new(4);
        let a = s.admit("c", &anon()).unwrap();
        s.shutdown();
        assert!(a.shutdown_token().is_cancelled());
        assert_eq!(s.admit("c", &anon()).err(), Some(Refused::ShuttingDown));
        let waiter = tokio::spawn({
            let s = s.clone();
            async move { s.closed().await }
        });
        tokio::task::yield_now().await;
        assert!(!waiter.is_finished());
        drop(a);
        tokio::time::timeout(Duration::from_secs(1), waiter)
            .await
            .unwrap()
            .unwrap();
    }
}
