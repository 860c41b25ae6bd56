//! One connection of either backend, leased from its pool for one operation, with
//! the few ways the store uses it: a statement, bound values, rows read by column
//! name. The store's queries are written once against this, in the SQL both SQLite
//! and PostgreSQL understand (`$1` parameters, `"user"` quoted).
//!
//! A lease that is not explicitly kept when the operation ends (it failed on the
//! database, timed out, or its caller went away mid-transaction) drops its connection
//! instead of returning it to the pool: an open transaction dies with it (SQLite
//! rolls back on close, PostgreSQL when the socket closes), a connection in an unknown
//! state is never handed to the next caller, and a connection to an unreachable
//! server is not pinged on the way back. The pool opens a fresh one when next asked.
use sqlx::pool::PoolConnection;
use sqlx::postgres::{PgArguments, PgRow};
use sqlx::sqlite::{SqliteArguments, SqliteRow};
use sqlx::{Postgres, Row as _, Sqlite};

/// A connection of either backend.
pub(super) enum Conn {
    Sqlite(PoolConnection<Sqlite>),
    Postgres(PoolConnection<Postgres>),
}

/// A connection leased for one operation; see the module's header for what happens
/// to one that is not kept.
pub(super) struct Lease {
    conn: Option<Conn>,
}

impl Lease {
    pub fn new(conn: Conn) -> Lease {
        Lease { conn: Some(conn) }
    }

    /// A statement on this connection.
    pub fn query<'c, 'q>(&'c mut self, sql: &'q str) -> Query<'c, 'q> {
        match self
            .conn
            .as_mut()
            .expect("a lease holds its connection until it drops")
        {
            Conn::Sqlite(c) => Query::Sqlite(c, sqlx::query(sql)),
            Conn::Postgres(c) => Query::Postgres(c, sqlx::query(sql)),
        }
    }

    /// What a `SELECT` in a write transaction ends with to hold its rows until the
    /// transaction ends, so that a concurrent delete of them waits (and one that
    /// committed first leaves nothing to find): ` FOR SHARE` on PostgreSQL; nothing on
    /// SQLite, whose write transactions run one at a time.
    pub fn share_lock(&self) -> &'static str {
        match self.conn {
            Some(Conn::Postgres(_)) => " FOR SHARE",
            _ => "",
        }
    }

    /// Returns the connection to its pool.
    pub fn keep(mut self) {
        // Dropping the pool connection returns it.
        drop(self.conn.take());
    }
}

impl Drop for Lease {
    fn drop(&mut self) {
        // Not kept: detach from the pool (which opens another when asked) and close.
        match self.conn.take() {
            Some(Conn::Sqlite(c)) => drop(c.detach()),
            Some(Conn::Postgres(c)) => drop(c.detach()),
            None => {}
        }
    }
}

/// A value both backends can bind.
pub(super) trait Param<'q>:
    'q
    + Send
    + sqlx::Encode<'q, Sqlite>
    + sqlx::Type<Sqlite>
    + sqlx::Encode<'q, Postgres>
    + sqlx::Type<Postgres>
{
}

impl<'q, T> Param<'q> for T where
    T: 'q
        + Send
        + sqlx::Encode<'q, Sqlite>
        + sqlx::Type<Sqlite>
        + sqlx::Encode<'q, Postgres>
        + sqlx::Type<Postgres>
{
}

/// A statement bound to the connection it runs on (so it cannot meet the other
/// backend's connection).
pub(super) enum Query<'c, 'q> {
    Sqlite(
        &'c mut sqlx::SqliteConnection,
        sqlx::query::Query<'q, Sqlite, SqliteArguments<'q>>,
    ),
    Postgres(
        &'c mut sqlx::PgConnection,
        sqlx::query::Query<'q, Postgres, PgArguments>,
    ),
}

impl<'q> Query<'_, 'q> {
    pub fn bind<T: Param<'q>>(self, value: T) -> Self {
        match self {
            Query::Sqlite(c, q) => Query::Sqlite(c, q.bind(value)),
            Query::Postgres(c, q) => Query::Postgres(c, q.bind(value)),
        }
    }

    /// Runs it; the number of rows it changed.
    pub async fn execute(self) -> Result<u64, sqlx::Error> {
        Ok(match self {
            Query::Sqlite(c, q) => q.execute(c).await?.rows_affected(),
            Query::Postgres(c, q) => q.execute(c).await?.rows_affected(),
        })
    }

    pub async fn fetch_optional(self) -> Result<Option<Row>, sqlx::Error> {
        Ok(match self {
            Query::Sqlite(c, q) => q.fetch_optional(c).await?.map(Row::Sqlite),
            Query::Postgres(c, q) => q.fetch_optional(c).await?.map(Row::Postgres),
        })
    }

    pub async fn fetch_one(self) -> Result<Row, sqlx::Error> {
        Ok(match self {
            Query::Sqlite(c, q) => Row::Sqlite(q.fetch_one(c).await?),
            Query::Postgres(c, q) => Row::Postgres(q.fetch_one(c).await?),
        })
    }

    pub async fn fetch_all(self) -> Result<Vec<Row>, sqlx::Error> {
        Ok(match self {
            Query::Sqlite(c, q) => q.fetch_all(c).await?.into_iter().map(Row::Sqlite).collect(),
            Query::Postgres(c, q) => q
                .fetch_all(c)
                .await?
                .into_iter()
                .map(Row::Postgres)
                .collect(),
        })
    }
}

/// A row of either backend.
pub(super) enum Row {
    Sqlite(SqliteRow),
    Postgres(PgRow),
}

impl Row {
    /// The value of a column, as a type both backends decode (SQLite's integers
    /// decode as `bool` as PostgreSQL's booleans do).
    pub fn get<T>(&self, column: &str) -> Result<T, sqlx::Error>
    where
        T: for<'r> sqlx::Decode<'r, Sqlite>
            + sqlx::Type<Sqlite>
            + for<'r> sqlx::Decode<'r, Postgres>
            + sqlx::Type<Postgres>,
    {
        match self {
            Row::Sqlite(r) => r.try_get(column),
            Row::Postgres(r) => r.try_get(column),
        }
    }
}
