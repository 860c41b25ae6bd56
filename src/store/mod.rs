//! Persistence: base persons, calibrations (each with its own generated model) and
//! finished sessions, in SQLite (the embedded default, [`sqlite`]) or PostgreSQL (for
//! several replicas on one database, [`postgres`]), chosen by the database URL. The
//! queries are written once (`conn`); each backend brings its pools, its
//! transactions and its migrations (`migrations/sqlite/`, `migrations/postgres/`).
//!
//! What every write promises, on both: it is one transaction, committed before the
//! caller answers (an acknowledged write survives a crash), stored whole or not at
//! all. What every operation promises: it ends within [`OPERATION_DEADLINE`]; a fault
//! a retry can mend (the database busy, full, unreachable, restarting) is
//! [`StoreError::Unavailable`], and the store recovers from it by itself, since a
//! connection that failed is closed and the next operation opens a fresh one.
//! [`Store::readiness`] says whether writes can succeed now.
//!
//! Session records and audit entries are pruned, each to its [`Retention`] (age and
//! number), by a task of the store.
//!
//! One file per entity, each an `impl Store` of its queries: `base_persons`,
//! `calibrations`, `sessions` (records and their pruning), `principals` (clients and
//! their hashed tokens), `audit` (the audit log, whose entries of changes go in the
//! changes' own transactions) and `health` (readiness and the write probe); this file holds what they share: opening, the backends, and
//! the read and write wrappers with their deadline.
pub mod audit;
mod base_persons;
mod calibrations;
mod conn;
mod error;
mod health;
pub mod idempotency;
pub mod postgres;
pub mod principals;
mod records;
mod schema;
mod sessions;
pub mod sqlite;

pub use audit::{AUDIT_RETENTION, Actor, Audit, AuditQuery, AuditRecord};
pub use error::{StoreError, Unavailable};
pub use health::{PING_DEADLINE, PROBE_DEADLINE};
pub use idempotency::{Answering, Sealed, StoredAnswer};
pub use principals::{ClientRow, ClientScope, Revocations, TokenOwner, TokenRow};
pub use records::{
    BasePersonRow, BasePersonSummary, CalibrationMode, CalibrationRow, CalibrationSummary,
    CalibrationUpdate, Erased, NewCalibration, UsedBasePerson,
};
pub use sessions::{Recorded, Retention, SessionRecord};

use conn::Lease;
use health::Health;
use std::sync::Arc;
use std::time::Duration;
use tokio_util::sync::CancellationToken;

/// Longest any store operation takes, waiting for a connection or a lock included;
/// past it the operation is abandoned (its transaction rolled back) and answered
/// `Unavailable::Timeout`. A request timeout should be longer.
pub const OPERATION_DEADLINE: Duration = Duration::from_secs(8);

/// The database; cheap to clone (everything is shared).
#[derive(Clone)]
pub struct Store {
    inner: Arc<Inner>,
}

struct Inner {
    backend: Backend,
    health: Health,
    retention: Retention,
    audit_retention: Retention,
    stop: CancellationToken,
}

enum Backend {
    Sqlite(sqlite::SqliteBackend),
    Postgres(postgres::PgBackend),
}

/// What a write must lock besides what it writes.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Lock {
    /// Rows of its own only.
    Rows,
    /// Every base person: the checks of names and hand sizes read them all.
    BasePersons,
}

/// Runs `f` within `limit`, or answers `Unavailable::Timeout` (dropping `f`, which
/// closes any connection it held).
async fn within<T>(
    limit: Duration,
    f: impl Future<Output = Result<T, StoreError>>,
) -> Result<T, StoreError> {
    tokio::time::timeout(limit, f)
        .await
        .map_err(|e| StoreError::unavailable(Unavailable::Timeout, e))?
}

fn to_json<T: serde::Serialize>(v: &T) -> String {
    // Serializing plain data with string keys cannot fail.
    serde_json::to_string(v).expect("serializable record")
}

fn from_json<T: serde::de::DeserializeOwned>(
    what: &'static str,
    id: &str,
    text: &str,
) -> Result<T, StoreError> {
    serde_json::from_str(text).map_err(|source| StoreError::Corrupt {
        what,
        id: id.to_string(),
        source,
    })
}

/// True when an error came from the database (so the connection is not trusted).
fn from_database(e: &StoreError) -> bool {
    matches!(e, StoreError::Db(_) | StoreError::Unavailable { .. })
}

impl Store {
    /// Opens (creating if missing) and migrates the database at `database_url`, e.g.
    /// `sqlite://handfit.db` or `postgres://user:password@host/db`, keeping session
    /// records to the default [`Retention`]. Errors name the database.
    pub async fn open(database_url: &str) -> Result<Store, StoreError> {
        Store::open_with(database_url, Retention::DEFAULT).await
    }

    /// [`Store::open`] with a retention of session records of its own. Starts the task
    /// that prunes them, so it must run inside a Tokio runtime.
    pub async fn open_with(database_url: &str, retention: Retention) -> Result<Store, StoreError> {
        Store::open_with_retentions(database_url, retention, AUDIT_RETENTION).await
    }

    /// [`Store::open_with`], with a retention of audit entries of its own too.
    pub async fn open_with_retentions(
        database_url: &str,
        retention: Retention,
        audit_retention: Retention,
    ) -> Result<Store, StoreError> {
        let url = database_url.trim();
        let backend = if url.starts_with("sqlite:") {
            Backend::Sqlite(sqlite::SqliteBackend::open(url).await?)
        } else if url.starts_with("postgres://") || url.starts_with("postgresql://") {
            Backend::Postgres(postgres::PgBackend::open(url).await?)
        } else {
            // Only the scheme: the rest may hold a password. Text without one (a plain
            // path) has none to hide.
            return Err(StoreError::Url {
                url: match url.split_once(':') {
                    Some((scheme, _)) => format!("{scheme}:..."),
                    None => url.to_string(),
                },
            });
        };
        let store = Store {
            inner: Arc::new(Inner {
                backend,
                health: Health::default(),
                retention,
                audit_retention,
                stop: CancellationToken::new(),
            }),
        };
        tokio::spawn(sessions::prune_periodically(
            Arc::downgrade(&store.inner),
            store.inner.stop.clone(),
        ));
        Ok(store)
    }

    /// `"sqlite"` or `"postgres"`.
    pub fn backend(&self) -> &'static str {
        match self.inner.backend {
            Backend::Sqlite(_) => "sqlite",
            Backend::Postgres(_) => "postgres",
        }
    }

    /// The database, named for messages (no password).
    pub fn what(&self) -> String {
        match &self.inner.backend {
            Backend::Sqlite(b) => b.what(),
            Backend::Postgres(b) => b.what(),
        }
    }

    /// Stops pruning and closes the pools (SQLite checkpoints the WAL as the last
    /// connection goes).
    pub async fn close(&self) {
        self.inner.stop.cancel();
        match &self.inner.backend {
            Backend::Sqlite(b) => b.close().await,
            Backend::Postgres(b) => b.close().await,
        }
    }

    /// A read: `body` on a leased connection, within the deadline. The connection goes
    /// back to the pool unless the database failed it.
    async fn read<T>(
        &self,
        body: impl AsyncFnOnce(&mut Lease) -> Result<T, StoreError>,
    ) -> Result<T, StoreError> {
        within(OPERATION_DEADLINE, async {
            let mut lease = match &self.inner.backend {
                Backend::Sqlite(b) => b.reader().await?,
                Backend::Postgres(b) => b.lease().await?,
            };
            let result = body(&mut lease).await;
            if !result.as_ref().is_err_and(from_database) {
                lease.keep();
            }
            result
        })
        .await
    }

    /// A write: `body` in one transaction, committed when it returns `Ok`, within the
    /// deadline. A refusal (a duplicate) is rolled back and the connection kept; any
    /// other failure closes the connection, which rolls back whatever was begun.
    async fn write<T>(
        &self,
        lock: Lock,
        body: impl AsyncFnOnce(&mut Lease) -> Result<T, StoreError>,
    ) -> Result<T, StoreError> {
        let result = within(OPERATION_DEADLINE, async {
            let mut lease = match &self.inner.backend {
                Backend::Sqlite(b) => b.begin().await?,
                Backend::Postgres(b) => b.begin(lock == Lock::BasePersons).await?,
            };
            match body(&mut lease).await {
                Ok(value) => {
                    lease.query("COMMIT").execute().await?;
                    lease.keep();
                    Ok(value)
                }
                Err(e) => {
                    if e.is_refusal() && lease.query("ROLLBACK").execute().await.is_ok() {
                        lease.keep();
                    }
                    Err(e)
                }
            }
        })
        .await;
        if let Err(e) = &result {
            self.inner.health.write_failed(e);
        }
        result
    }
}
