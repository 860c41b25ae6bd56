//! Whether the store can take writes now: the failure the last writes found, the
//! readiness check (a read, and a write probe while writes have been failing), and
//! their deadlines.
use super::{Backend, Lock, Store, StoreError, Unavailable, within};
use crate::clock::now_rfc3339;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Longest the readiness check waits for the database to answer a read.
pub const PING_DEADLINE: Duration = Duration::from_secs(2);
/// Longest the readiness check's write probe may take.
pub const PROBE_DEADLINE: Duration = Duration::from_millis(1500);
/// A write probe that failed is not tried again sooner than this.
const PROBE_EVERY: Duration = Duration::from_secs(1);
/// Bytes the probe writes: more than a calibration, so a disk with room for the probe
/// has room for the writes clients make.
const PROBE_BYTES: usize = 64 * 1024;

/// Whether writes succeed, as the last writes found.
#[derive(Default)]
pub(super) struct Health {
    /// Set by a write that failed for a reason a retry can mend; cleared only by the
    /// readiness check's probe: on a nearly full disk small writes (a session record)
    /// may succeed while a calibration does not, and must not make the server ready.
    failing: Mutex<Option<Unavailable>>,
    /// When the last write probe ran and what it found.
    probe: tokio::sync::Mutex<Option<(Instant, Option<Unavailable>)>>,
}

impl Health {
    pub(super) fn failing(&self) -> Option<Unavailable> {
        *self.failing.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// A write failed; when a retry can mend it, the server is unready until a probe
    /// succeeds.
    pub(super) fn write_failed(&self, e: &StoreError) {
        let Some(kind) = e.unavailable_kind() else {
            return;
        };
        let mut failing = self.failing.lock().unwrap_or_else(|p| p.into_inner());
        if failing.is_none() {
            tracing::error!(
                error = %crate::error_chain::chain(e),
                "writes to the database fail; the server reports itself unready until a write probe succeeds"
            );
        }
        *failing = Some(kind);
    }

    pub(super) fn probe_succeeded(&self) {
        let mut failing = self.failing.lock().unwrap_or_else(|p| p.into_inner());
        if failing.take().is_some() {
            tracing::info!("writes to the database succeed again");
        }
    }
}

impl Store {
    /// True when the database answers a read (within [`PING_DEADLINE`]) and, for
    /// SQLite, its file is still the one opened.
    pub async fn ping(&self) -> Result<(), StoreError> {
        if let Backend::Sqlite(b) = &self.inner.backend {
            b.check_file()?;
        }
        within(
            PING_DEADLINE,
            self.read(async |c| {
                c.query("SELECT 1").execute().await?;
                Ok(())
            }),
        )
        .await
    }

    /// Ready when the database answers and writes can succeed: after a write failed
    /// for a reason a retry can mend, not until a write has succeeded since, which
    /// this tries itself (a 64 KiB probe, at most once a second) so that a server
    /// taken out of rotation notices when it can come back.
    pub async fn readiness(&self) -> Result<(), StoreError> {
        self.ping().await?;
        if self.inner.health.failing().is_none() {
            return Ok(());
        }
        let mut last = self.inner.health.probe.lock().await;
        if let Some((at, Some(kind))) = *last
            && at.elapsed() < PROBE_EVERY
        {
            return Err(StoreError::unavailable(kind, ProbeFailed));
        }
        // Another caller's probe may have succeeded while this one waited.
        if self.inner.health.failing().is_none() {
            return Ok(());
        }
        let mut payload = vec![0u8; PROBE_BYTES];
        rand::RngCore::fill_bytes(&mut rand::rng(), &mut payload);
        let result = within(
            PROBE_DEADLINE,
            self.write(Lock::Rows, async |c| {
                c.query("UPDATE write_probe SET payload = $1, written_at = $2 WHERE id = 1")
                    .bind(payload)
                    .bind(now_rfc3339())
                    .execute()
                    .await?;
                Ok(())
            }),
        )
        .await;
        if result.is_ok() {
            self.inner.health.probe_succeeded();
        }
        *last = Some((
            Instant::now(),
            result
                .as_ref()
                .err()
                .map(|e| e.unavailable_kind().unwrap_or(Unavailable::Storage)),
        ));
        result
    }
}

/// The readiness check's write probe failed less than a second ago.
#[derive(Debug, thiserror::Error)]
#[error("the last write probe failed")]
struct ProbeFailed;
