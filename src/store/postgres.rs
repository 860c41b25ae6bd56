//! The PostgreSQL backend, for several servers (replicas) on one database.
//!
//! Designed for a database that may vanish from under a replica (network cut, server
//! killed and restarted) without the replica hanging or needing a restart of its own:
//! - every operation of the store has a deadline ([`super::OPERATION_DEADLINE`]); a
//!   connection whose operation failed on the database or ran out of time is closed,
//!   not returned to the pool (`conn`), so one whose peer is gone is never
//!   used, or pinged on the way back, again;
//! - a pooled connection is pinged before it is handed out (a server restarted since
//!   has closed it), and opening or pinging one is bounded by [`ACQUIRE_TIMEOUT`];
//! - the server side bounds what a lost replica can hold: `statement_timeout`,
//!   `lock_timeout`, and `idle_in_transaction_session_timeout` so that a transaction
//!   left open by a replica cut off mid-write releases its locks;
//! - nothing is kept between connections, so a reconnect is all a recovery needs.
//!
//! Isolation is PostgreSQL's default, read committed. The one rule that spans rows
//! (hand sizes of base persons at least 0.05 cm apart, checked before a write) is kept
//! by locking the `settings` row at the start of every write to base persons, so
//! those writes go one at a time across replicas, as SQLite's single writer does.
use super::conn::{Conn, Lease};
use super::error::{StoreError, Unavailable};
use super::schema;
use sqlx::postgres::{PgConnectOptions, PgPool, PgPoolOptions};
use std::str::FromStr;
use std::time::Duration;

/// The database's tables and views, for [`schema::inspect`].
const TABLES: &str = "SELECT table_name::text FROM information_schema.tables WHERE table_schema = current_schema() ORDER BY 1";

pub(super) static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("migrations/postgres");

/// Connections per server; three replicas take 30 of PostgreSQL's default 100.
pub const MAX_CONNECTIONS: u32 = 10;
/// Longest wait for a pooled connection, opening or pinging one included.
pub const ACQUIRE_TIMEOUT: Duration = Duration::from_secs(3);
/// Server side: a statement running longer is cancelled (`57014`, answered 503).
pub const STATEMENT_TIMEOUT: Duration = Duration::from_secs(7);
/// Server side: a wait for a row lock longer than this fails (`55P03`, answered 503),
/// as SQLite's busy timeout does.
pub const LOCK_TIMEOUT: Duration = super::sqlite::BUSY_TIMEOUT;
/// Server side: a transaction idle this long (its replica lost) is ended and its
/// locks released.
pub const IDLE_IN_TRANSACTION_TIMEOUT: Duration = Duration::from_secs(15);

pub(super) struct PgBackend {
    pool: PgPool,
    what: String,
}

fn ms(d: Duration) -> String {
    format!("{}ms", d.as_millis())
}

impl PgBackend {
    /// Connects, refuses a database that holds another application's tables, and
    /// migrates (sqlx takes an advisory lock, so replicas starting at once migrate one
    /// after another).
    pub async fn open(url: &str) -> Result<PgBackend, StoreError> {
        let options = PgConnectOptions::from_str(url).map_err(|source| StoreError::Open {
            // The URL may hold a password: say only that it is a PostgreSQL URL.
            what: "PostgreSQL database (the URL cannot be read)".into(),
            source,
        })?;
        let what = format!(
            "PostgreSQL database {:?} on {}:{} as {:?}",
            options
                .get_database()
                .unwrap_or_else(|| options.get_username()),
            options.get_host(),
            options.get_port(),
            options.get_username(),
        );
        let options = options.application_name("handfit").options([
            ("statement_timeout", ms(STATEMENT_TIMEOUT)),
            ("lock_timeout", ms(LOCK_TIMEOUT)),
            (
                "idle_in_transaction_session_timeout",
                ms(IDLE_IN_TRANSACTION_TIMEOUT),
            ),
        ]);
        let open_err = |source| StoreError::Open {
            what: what.clone(),
            source,
        };
        let pool = PgPoolOptions::new()
            .max_connections(MAX_CONNECTIONS)
            .min_connections(0)
            .acquire_timeout(ACQUIRE_TIMEOUT)
            .test_before_acquire(true)
            .idle_timeout(Duration::from_secs(60))
            .max_lifetime(Duration::from_secs(30 * 60))
            .connect_with(options)
            .await
            .map_err(open_err)?;
        let found = {
            let mut conn = pool.acquire().await.map_err(open_err)?;
            schema::inspect::<sqlx::Postgres>(&mut conn, TABLES, &MIGRATOR)
                .await
                .map_err(open_err)?
        };
        if let Some(found) = found {
            pool.close().await;
            return Err(StoreError::Foreign { what, found });
        }
        if let Err(source) = MIGRATOR.run(&pool).await {
            pool.close().await;
            return Err(StoreError::Migrate { what, source });
        }
        Ok(PgBackend { pool, what })
    }

    pub fn what(&self) -> String {
        self.what.clone()
    }

    /// A connection with a transaction begun on it; `lock_base_persons` first locks
    /// the `settings` row (see the module's header).
    pub async fn begin(&self, lock_base_persons: bool) -> Result<Lease, StoreError> {
        let mut lease = self.lease().await?;
        lease.query("BEGIN").execute().await?;
        if lock_base_persons {
            lease
                .query("SELECT id FROM settings WHERE id = 1 FOR UPDATE")
                .fetch_one()
                .await?;
        }
        Ok(lease)
    }

    /// A pooled connection. No connection within [`ACQUIRE_TIMEOUT`] (sqlx retries a
    /// refused connect until then) means the server cannot be reached.
    pub async fn lease(&self) -> Result<Lease, StoreError> {
        match self.pool.acquire().await {
            Ok(c) => Ok(Lease::new(Conn::Postgres(c))),
            Err(e @ sqlx::Error::PoolTimedOut) => {
                Err(StoreError::unavailable(Unavailable::Unreachable, e))
            }
            Err(e) => Err(e.into()),
        }
    }

    pub async fn close(&self) {
        self.pool.close().await;
    }
}
