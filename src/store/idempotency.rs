//! Stored answers of writes sent with an `Idempotency-Key` (what is stored, and why so,
//! is in SQLite's migration 0007). A write that carries one inserts its sealed answer
//! in its own transaction (`Sealed::write_in`): if another write with the same key
//! committed first, the insert finds it and the whole write is rolled back as
//! [`StoreError::KeyTaken`], so there is one stored object per key whatever races.
//! Expired answers are pruned with the session records.
use super::conn::Lease;
use super::{Store, StoreError};
use crate::clock::now_rfc3339;
use std::time::{Duration, SystemTime};

/// The unexpired answer stored under a key's digest (`$1`, at the time `$2`): what a
/// replay reads, and what a rate limit asks about.
const LIVE_ANSWER: &str = "FROM idempotency WHERE key_hash = $1 AND expires_at >= $2";

/// An answer ready to be stored with its write.
#[derive(Debug, Clone)]
pub struct Sealed {
    pub key_hash: String,
    pub fingerprint: String,
    pub status: u16,
    pub nonce: Vec<u8>,
    pub sealed: Vec<u8>,
    /// The calibration the answer is about (erased with it).
    pub object: Option<String>,
    pub ttl: Duration,
}

/// A stored answer, as read back.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StoredAnswer {
    pub fingerprint: String,
    pub status: u16,
    pub nonce: Vec<u8>,
    pub sealed: Vec<u8>,
}

/// Renders the sealed answer of a write from what it wrote, inside its transaction.
pub type Answering<'a, T> = &'a (dyn Fn(&T) -> Sealed + Send + Sync);

fn rfc3339(t: SystemTime) -> String {
    humantime::format_rfc3339_millis(t).to_string()
}

impl Sealed {
    /// Inserts this answer in the transaction `c` is in; an unexpired answer stored
    /// under the same key is [`StoreError::KeyTaken`] (the transaction must roll back).
    pub(super) async fn write_in(&self, c: &mut Lease) -> Result<(), StoreError> {
        let now = SystemTime::now();
        let n = c
            .query(
                "INSERT INTO idempotency (key_hash, fingerprint, status, nonce, sealed, object, created_at, expires_at) VALUES ($1, $2, $3, $4, $5, $6, $7, $8) ON CONFLICT (key_hash) DO UPDATE SET fingerprint = excluded.fingerprint, status = excluded.status, nonce = excluded.nonce, sealed = excluded.sealed, object = excluded.object, created_at = excluded.created_at, expires_at = excluded.expires_at WHERE idempotency.expires_at < $7",
            )
            .bind(self.key_hash.as_str())
            .bind(self.fingerprint.as_str())
            .bind(i32::from(self.status))
            .bind(self.nonce.clone())
            .bind(self.sealed.clone())
            .bind(self.object.as_deref())
            .bind(rfc3339(now))
            .bind(rfc3339(now + self.ttl))
            .execute()
            .await?;
        if n == 0 {
            return Err(StoreError::KeyTaken);
        }
        Ok(())
    }
}

/// Writes the answer of a write, when it has one to store.
pub(super) async fn answer_in<T>(
    c: &mut Lease,
    answering: Option<Answering<'_, T>>,
    written: &T,
) -> Result<(), StoreError> {
    match answering {
        Some(render) => render(written).write_in(c).await,
        None => Ok(()),
    }
}

impl Store {
    /// The unexpired answer stored under this key, if any.
    pub async fn stored_answer(&self, key_hash: &str) -> Result<Option<StoredAnswer>, StoreError> {
        let row = self
            .read(async |c| {
                Ok(c.query(&format!(
                    "SELECT fingerprint, status, nonce, sealed {LIVE_ANSWER}"
                ))
                .bind(key_hash)
                .bind(now_rfc3339())
                .fetch_optional()
                .await?)
            })
            .await?;
        let Some(r) = row else { return Ok(None) };
        let status: i32 = r.get("status")?;
        Ok(Some(StoredAnswer {
            fingerprint: r.get("fingerprint")?,
            status: u16::try_from(status).unwrap_or(500),
            nonce: r.get("nonce")?,
            sealed: r.get("sealed")?,
        }))
    }

    /// Whether an answer is stored under `key_hash` (as [`Store::stored_answer`] finds
    /// one), without reading it.
    pub async fn answer_stored(&self, key_hash: &str) -> Result<bool, StoreError> {
        self.read(async |c| {
            Ok(c.query(&format!("SELECT 1 AS there {LIVE_ANSWER}"))
                .bind(key_hash)
                .bind(now_rfc3339())
                .fetch_optional()
                .await?
                .is_some())
        })
        .await
    }

    /// Deletes expired answers, in batches as the other prunes do (so a backlog does
    /// not hold the write lock in one long transaction); how many.
    pub async fn prune_idempotency(&self) -> Result<u64, StoreError> {
        self.delete_older(
            "DELETE FROM idempotency WHERE key_hash IN (SELECT key_hash FROM idempotency WHERE expires_at < $1 ORDER BY expires_at LIMIT $2)",
            &now_rfc3339(),
        )
        .await
    }
}
