//! Records of finished sessions, and their pruning to a [`Retention`].
use super::{Inner, Lock, Store, StoreError};
use std::sync::Weak;
use std::time::{Duration, SystemTime};
use tokio_util::sync::CancellationToken;

/// How often session records are pruned to the retention.
const PRUNE_EVERY: Duration = Duration::from_secs(60);
/// Rows deleted per transaction when pruning (session records, audit entries), so the
/// write lock is held briefly.
pub(super) const PRUNE_BATCH: i64 = 5000;

/// Runs `batch`, a delete of at most [`PRUNE_BATCH`] rows, until one deletes fewer;
/// how many it deleted in all.
pub(super) async fn in_batches<F>(batch: impl Fn() -> F) -> Result<u64, StoreError>
where
    F: Future<Output = Result<u64, StoreError>>,
{
    let mut deleted = 0;
    loop {
        let n = batch().await?;
        deleted += n;
        if n < PRUNE_BATCH as u64 {
            return Ok(deleted);
        }
    }
}

/// How many finished sessions' records are kept, and for how long.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Retention {
    /// Records of sessions that ended longer ago are deleted.
    pub max_age: Duration,
    /// Past this many, the oldest are deleted.
    pub max_rows: u64,
}

impl Retention {
    pub const DEFAULT: Retention = Retention {
        max_age: Duration::from_secs(30 * 24 * 3600),
        max_rows: 100_000,
    };

    /// The time `max_age` ago as the stores write times (RFC 3339, UTC, milliseconds):
    /// what is older goes. `None` when that is before 1970, so nothing is too old.
    pub(super) fn cutoff(&self) -> Option<String> {
        SystemTime::now()
            .checked_sub(self.max_age)
            .filter(|t| *t > SystemTime::UNIX_EPOCH)
            .map(|t| humantime::format_rfc3339_millis(t).to_string())
    }
}

impl Default for Retention {
    fn default() -> Retention {
        Retention::DEFAULT
    }
}

/// One finished WebSocket session.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct SessionRecord {
    pub id: String,
    pub calibration_id: String,
    /// RFC 3339.
    pub started_at: String,
    pub ended_at: String,
    pub frames: u64,
    pub errors: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub close_code: Option<u16>,
    /// The principal that opened it; absent in the open mode.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub client: Option<String>,
}

/// What became of a session's record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Recorded {
    Stored,
    /// Not stored: its calibration is no longer there.
    CalibrationGone,
}

impl Store {
    /// Runs `sql`, a delete of at most `$2` rows older than `$1` (`cutoff`, a time as
    /// the stores write them), with [`PRUNE_BATCH`] rows at a time until fewer are
    /// left; how many it deleted.
    pub(super) async fn delete_older(
        &self,
        sql: &'static str,
        cutoff: &str,
    ) -> Result<u64, StoreError> {
        in_batches(|| {
            self.write(Lock::Rows, async move |c| {
                Ok(c.query(sql)
                    .bind(cutoff)
                    .bind(PRUNE_BATCH)
                    .execute()
                    .await?)
            })
        })
        .await
    }

    /// Stores a finished session's record, while its calibration is stored. Writing
    /// the same record again (a retry after an answer that was lost) stores it once.
    ///
    /// Decision: a session that ends after its calibration was deleted or erased, on
    /// this server or another, leaves no record ([`Recorded::CalibrationGone`]). The
    /// record would name a calibration that is gone, and after `DELETE
    /// /v1/users/{user}` it would put the erased user's data back. The calibration's
    /// row is read with a share lock on PostgreSQL (SQLite runs one write transaction
    /// at a time), and [`Store::erase_user`] deletes a calibration before its records,
    /// so an erasure and a record cannot interleave into a record left behind.
    pub async fn record_session(&self, rec: &SessionRecord) -> Result<Recorded, StoreError> {
        self.write(Lock::Rows, async |c| {
            let there = format!(
                "SELECT 1 AS there FROM calibrations WHERE id = $1{}",
                c.share_lock()
            );
            if c.query(&there)
                .bind(rec.calibration_id.as_str())
                .fetch_optional()
                .await?
                .is_none()
            {
                return Ok(Recorded::CalibrationGone);
            }
            c.query(
                "INSERT INTO sessions (id, calibration_id, started_at, ended_at, frames, errors, close_code, client) VALUES ($1, $2, $3, $4, $5, $6, $7, $8) ON CONFLICT (id) DO NOTHING",
            )
            .bind(rec.id.as_str())
            .bind(rec.calibration_id.as_str())
            .bind(rec.started_at.as_str())
            .bind(rec.ended_at.as_str())
            .bind(i64::try_from(rec.frames).unwrap_or(i64::MAX))
            .bind(i64::try_from(rec.errors).unwrap_or(i64::MAX))
            .bind(rec.close_code.map(i64::from))
            .bind(rec.client.as_deref())
            .execute()
            .await?;
            Ok(Recorded::Stored)
        })
        .await
    }

    /// The most recently ended sessions, newest first.
    pub async fn recent_sessions(&self, limit: usize) -> Result<Vec<SessionRecord>, StoreError> {
        let limit = i64::try_from(limit).unwrap_or(i64::MAX);
        let rows = self
            .read(async |c| {
                Ok(c
                    .query(
                        "SELECT id, calibration_id, started_at, ended_at, frames, errors, close_code, client FROM sessions ORDER BY ended_at DESC, id LIMIT $1",
                    )
                    .bind(limit)
                    .fetch_all()
                    .await?)
            })
            .await?;
        rows.iter()
            .map(|r| {
                let frames: i64 = r.get("frames")?;
                let errors: i64 = r.get("errors")?;
                let close_code: Option<i64> = r.get("close_code")?;
                Ok(SessionRecord {
                    id: r.get("id")?,
                    calibration_id: r.get("calibration_id")?,
                    started_at: r.get("started_at")?,
                    ended_at: r.get("ended_at")?,
                    frames: frames.max(0) as u64,
                    errors: errors.max(0) as u64,
                    close_code: close_code.and_then(|c| u16::try_from(c).ok()),
                    client: r.get("client")?,
                })
            })
            .collect()
    }

    /// The number of session records stored.
    pub async fn count_sessions(&self) -> Result<u64, StoreError> {
        self.read(async |c| {
            let n: i64 = c
                .query("SELECT COUNT(*) AS n FROM sessions")
                .fetch_one()
                .await?
                .get("n")?;
            Ok(n.max(0) as u64)
        })
        .await
    }

    /// Deletes the session records the retention does not keep: those that ended
    /// before `max_age` ago, then the oldest past `max_rows`. Returns how many. Runs
    /// every minute by itself; in batches, so other writes wait little.
    pub async fn prune_sessions(&self) -> Result<u64, StoreError> {
        let retention = self.inner.retention;
        let mut deleted = 0;
        if let Some(cutoff) = retention.cutoff() {
            deleted += self
                .delete_older(
                    "DELETE FROM sessions WHERE id IN (SELECT id FROM sessions WHERE ended_at < $1 ORDER BY ended_at LIMIT $2)",
                    &cutoff,
                )
                .await?;
        }
        // The oldest record kept: the `max_rows`-th newest.
        let keep = i64::try_from(retention.max_rows.max(1) - 1).unwrap_or(i64::MAX);
        loop {
            let oldest = self
                .read(async |c| {
                    Ok(c.query(
                        "SELECT ended_at, id FROM sessions ORDER BY ended_at DESC, id DESC LIMIT 1 OFFSET $1",
                    )
                    .bind(keep)
                    .fetch_optional()
                    .await?)
                })
                .await?;
            let Some(oldest) = oldest else { break };
            let (ended_at, id): (String, String) = (oldest.get("ended_at")?, oldest.get("id")?);
            let n = self
                .write(Lock::Rows, async |c| {
                    Ok(c.query(
                        "DELETE FROM sessions WHERE id IN (SELECT id FROM sessions WHERE ended_at < $1 OR (ended_at = $1 AND id < $2) ORDER BY ended_at, id LIMIT $3)",
                    )
                    .bind(ended_at.as_str())
                    .bind(id.as_str())
                    .bind(PRUNE_BATCH)
                    .execute()
                    .await?)
                })
                .await?;
            deleted += n;
            if n < PRUNE_BATCH as u64 {
                break;
            }
        }
        if deleted > 0 {
            tracing::info!(deleted, "session records pruned to the retention");
        }
        Ok(deleted)
    }
}

/// Prunes session records every [`PRUNE_EVERY`], the first time at once, until the
/// store is closed or dropped.
pub(super) async fn prune_periodically(store: Weak<Inner>, stop: CancellationToken) {
    let mut every = tokio::time::interval(PRUNE_EVERY);
    every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            () = stop.cancelled() => return,
            _ = every.tick() => {}
        }
        let Some(inner) = store.upgrade() else { return };
        let store = Store { inner };
        if let Err(e) = store.prune_sessions().await {
            tracing::warn!(error = %crate::error_chain::chain(&e), "session records could not be pruned; trying again later");
        }
        if let Err(e) = store.prune_idempotency().await {
            tracing::warn!(error = %crate::error_chain::chain(&e), "expired idempotent answers could not be pruned; trying again later");
        }
        if let Err(e) = store.prune_audit().await {
            tracing::warn!(error = %crate::error_chain::chain(&e), "audit entries could not be pruned; trying again later");
        }
        if let Err(e) = store.prune_erasures().await {
            tracing::warn!(error = %crate::error_chain::chain(&e), "erasures could not be pruned; trying again later");
        }
    }
}
