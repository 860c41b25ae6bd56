//! The audit log: who did what to which object, when, from where, and the outcome.
//! An entry of a change is written by the change's own write, in its transaction
//! (`Audit::write_in`), so a change that did not commit has no entry and every
//! committed change has one; an entry of a refusal is a write of its own
//! ([`Store::audit_refusal`]). Entries are pruned to their own [`Retention`] with the
//! session records.
use super::conn::Lease;
use super::sessions::{PRUNE_BATCH, in_batches};
use super::{Lock, Retention, Store, StoreError};
use crate::clock::now_rfc3339;
use std::time::Duration;

/// The default retention of audit entries: a year, at most ten million.
pub const AUDIT_RETENTION: Retention = Retention {
    max_age: Duration::from_secs(365 * 24 * 3600),
    max_rows: 10_000_000,
};

/// Who acts and from where, as the service knows it; `principal` is `None` for the
/// anonymous client of the open mode.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Actor {
    pub principal: Option<String>,
    pub principal_name: Option<String>,
    pub address: Option<String>,
}

/// An entry to be written: an actor's action on an object.
#[derive(Debug, Clone)]
pub struct Audit {
    pub actor: Actor,
    /// E.g. `calibration.create`.
    pub action: &'static str,
    /// The object's id or name; a create fills in the id it drew when this is `None`.
    pub object: Option<String>,
    /// What the action changed, when more than the object says (JSON).
    pub detail: Option<serde_json::Value>,
}

/// A stored entry, as `GET /v1/audit` lists it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AuditRecord {
    pub seq: i64,
    pub at: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub principal: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub principal_name: Option<String>,
    pub action: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub object: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub address: Option<String>,
    /// `ok`, or the problem code the action was refused with.
    pub outcome: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detail: Option<serde_json::Value>,
}

/// Which entries to list, newest first.
#[derive(Debug, Clone, Default)]
pub struct AuditQuery {
    /// Entries with a smaller sequence number only (the next page).
    pub before: Option<i64>,
    pub principal: Option<String>,
    pub action: Option<String>,
    pub object: Option<String>,
    pub limit: usize,
}

impl Audit {
    pub fn new(actor: &Actor, action: &'static str, object: Option<&str>) -> Audit {
        Audit {
            actor: actor.clone(),
            action,
            object: object.map(str::to_string),
            detail: None,
        }
    }

    pub fn with_detail(mut self, detail: serde_json::Value) -> Audit {
        self.detail = Some(detail);
        self
    }

    /// Writes this entry, outcome `ok`, in the transaction `c` is in; `drawn` is the
    /// id of what the write created, for an entry without an object.
    pub(super) async fn write_in(
        &self,
        c: &mut Lease,
        drawn: Option<&str>,
    ) -> Result<(), StoreError> {
        self.insert(c, "ok", drawn).await
    }

    async fn insert(
        &self,
        c: &mut Lease,
        outcome: &str,
        drawn: Option<&str>,
    ) -> Result<(), StoreError> {
        c.query(
            "INSERT INTO audit (at, principal, principal_name, action, object, address, outcome, detail) VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
        )
        .bind(now_rfc3339())
        .bind(self.actor.principal.as_deref())
        .bind(self.actor.principal_name.as_deref())
        .bind(self.action)
        .bind(self.object.as_deref().or(drawn))
        .bind(self.actor.address.as_deref())
        .bind(outcome)
        .bind(self.detail.as_ref().map(super::to_json))
        .execute()
        .await?;
        Ok(())
    }
}

impl Store {
    /// Records a refused action (`outcome` is the problem code), in a write of its own.
    pub async fn audit_refusal(&self, entry: &Audit, outcome: &str) -> Result<(), StoreError> {
        self.write(Lock::Rows, async |c| entry.insert(c, outcome, None).await)
            .await
    }

    /// Entries newest first, filtered.
    pub async fn list_audit(&self, q: &AuditQuery) -> Result<Vec<AuditRecord>, StoreError> {
        let limit = i64::try_from(q.limit).unwrap_or(i64::MAX);
        let rows = self
            .read(async |c| {
                Ok(c.query(
                    "SELECT seq, at, principal, principal_name, action, object, address, outcome, detail FROM audit WHERE ($1 IS NULL OR seq < $1) AND ($2 IS NULL OR principal = $2) AND ($3 IS NULL OR action = $3) AND ($4 IS NULL OR object = $4) ORDER BY seq DESC LIMIT $5",
                )
                .bind(q.before)
                .bind(q.principal.as_deref())
                .bind(q.action.as_deref())
                .bind(q.object.as_deref())
                .bind(limit)
                .fetch_all()
                .await?)
            })
            .await?;
        rows.iter()
            .map(|r| {
                let seq: i64 = r.get("seq")?;
                let detail: Option<String> = r.get("detail")?;
                Ok(AuditRecord {
                    detail: detail
                        .map(|d| super::from_json("audit entry", &seq.to_string(), &d))
                        .transpose()?,
                    at: r.get("at")?,
                    principal: r.get("principal")?,
                    principal_name: r.get("principal_name")?,
                    action: r.get("action")?,
                    object: r.get("object")?,
                    address: r.get("address")?,
                    outcome: r.get("outcome")?,
                    seq,
                })
            })
            .collect()
    }

    /// Deletes the entries the audit retention does not keep (older than its age, then
    /// the oldest past its rows), in batches; how many.
    pub async fn prune_audit(&self) -> Result<u64, StoreError> {
        let retention = self.inner.audit_retention;
        let mut deleted = 0;
        if let Some(cutoff) = retention.cutoff() {
            deleted += self
                .delete_older(
                    "DELETE FROM audit WHERE seq IN (SELECT seq FROM audit WHERE at < $1 ORDER BY seq LIMIT $2)",
                    &cutoff,
                )
                .await?;
        }
        // Sequence numbers grow with time: keep the `max_rows` largest.
        let keep = i64::try_from(retention.max_rows.max(1) - 1).unwrap_or(i64::MAX);
        deleted += in_batches(|| {
            self.write(Lock::Rows, async move |c| {
                Ok(c.query(
                    "DELETE FROM audit WHERE seq IN (SELECT seq FROM audit WHERE seq < (SELECT seq FROM audit ORDER BY seq DESC LIMIT 1 OFFSET $1) ORDER BY seq LIMIT $2)",
                )
                .bind(keep)
                .bind(PRUNE_BATCH)
                .execute()
                .await?)
            })
        })
        .await?;
        if deleted > 0 {
            tracing::info!(deleted, "audit entries pruned to the retention");
        }
        Ok(deleted)
    }
}
