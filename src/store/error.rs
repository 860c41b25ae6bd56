//! The one error type of the store, and the sorting of database errors into faults a
//! retry can mend (the database busy, full, unreachable, too slow) and faults it
//! cannot (a corrupt file, a bug).
use crate::estimation::EstimationError;
use crate::estimation::user_model::MIN_HAND_SIZE_GAP_CM;

/// Why the database cannot serve now; each kind says how long a client should wait.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unavailable {
    /// A write lock held elsewhere past the busy or lock timeout, a deadlock, a
    /// serialization failure.
    Busy,
    /// The disk (or the database server's storage) is full.
    Full,
    /// Reading or writing the storage failed, or the database file was removed or
    /// replaced while the server ran.
    Storage,
    /// The database server cannot be reached, refused the connection, or is restarting.
    Unreachable,
    /// No answer within the store's deadline.
    Timeout,
}

impl Unavailable {
    /// What a client is told (no paths, hosts or messages of the database).
    pub fn detail(self) -> &'static str {
        match self {
            Unavailable::Busy => "the database is busy (a write lock is held elsewhere)",
            Unavailable::Full => "the database's storage is full",
            Unavailable::Storage => "the database's storage cannot be read or written",
            Unavailable::Unreachable => "the database cannot be reached",
            Unavailable::Timeout => "the database did not answer in time",
        }
    }

    /// Seconds after which trying again may succeed (`Retry-After`): a lock is usually
    /// released within a second; a full disk or a restarting database takes longer.
    pub fn retry_after_s(self) -> u32 {
        match self {
            Unavailable::Busy => 1,
            Unavailable::Timeout | Unavailable::Unreachable => 2,
            Unavailable::Full | Unavailable::Storage => 5,
        }
    }
}

/// The one error type of the store. `DuplicateName`/`DuplicateHandSize` are the
/// caller's fault (conflicts); `Unavailable` is a fault a retry can mend; the others
/// are faults of the database or its contents.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error(
        "database URL {url:?} is not understood: give sqlite://relative.db, sqlite:///absolute.db or postgres://USER:PASSWORD@HOST/DB"
    )]
    Url { url: String },
    /// SQLite creates a missing database file but not its folder, and says only
    /// "unable to open database file" then.
    #[error(
        "cannot open {what}: the database folder {folder} does not exist (handfit creates the database file, not folders)"
    )]
    NoFolder { what: String, folder: String },
    /// `what` names the database without secrets, e.g. `database file /var/lib/x.db`.
    #[error("cannot open {what}")]
    Open {
        what: String,
        #[source]
        source: sqlx::Error,
    },
    #[error(
        "{what} is not a handfit database ({found}); it was left as it is: give --database-url a new file or database, or handfit's own"
    )]
    Foreign { what: String, found: String },
    #[error("cannot migrate {what}")]
    Migrate {
        what: String,
        #[source]
        source: sqlx::migrate::MigrateError,
    },
    #[error("a base person named {0:?} exists already")]
    DuplicateName(String),
    #[error(
        "base person {name:?} has the same hand size ({hand_size_cm} cm); hand sizes of base persons must differ by at least {MIN_HAND_SIZE_GAP_CM} cm"
    )]
    DuplicateHandSize { name: String, hand_size_cm: f64 },
    /// Another write with the same idempotency key committed first: this one is
    /// rolled back, and its caller answers with what was stored.
    #[error("a write with this Idempotency-Key was stored first")]
    KeyTaken,
    /// Client names are unique, deleted clients' included (their entries name them).
    #[error(
        "the client name {0:?} is taken (by a client, or by one deleted: names are not used twice)"
    )]
    DuplicateClient(String),
    #[error("{}", kind.detail())]
    Unavailable {
        kind: Unavailable,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    #[error("database error")]
    Db(#[source] sqlx::Error),
    #[error("stored {what} {id} cannot be read")]
    Corrupt {
        what: &'static str,
        id: String,
        #[source]
        source: serde_json::Error,
    },
    /// A stored value outside what the schema allows.
    #[error("stored {what} {id} holds {detail}, which is not allowed")]
    Invalid {
        what: &'static str,
        id: String,
        detail: String,
    },
    #[error("the stored model of calibration {id} cannot be prepared")]
    Model {
        id: String,
        #[source]
        source: EstimationError,
    },
}

impl StoreError {
    pub(super) fn unavailable(
        kind: Unavailable,
        source: impl Into<Box<dyn std::error::Error + Send + Sync>>,
    ) -> StoreError {
        StoreError::Unavailable {
            kind,
            source: source.into(),
        }
    }

    /// A refusal of the request's content, decided before anything was written: the
    /// transaction is rolled back and its connection kept.
    pub(super) fn is_refusal(&self) -> bool {
        matches!(
            self,
            StoreError::DuplicateName(_)
                | StoreError::DuplicateHandSize { .. }
                | StoreError::DuplicateClient(_)
                | StoreError::KeyTaken
        )
    }

    /// Some kind when a retry can help.
    pub fn unavailable_kind(&self) -> Option<Unavailable> {
        match self {
            StoreError::Unavailable { kind, .. } => Some(*kind),
            _ => None,
        }
    }
}

/// Every database error becomes a `StoreError` here, sorted by whether retrying helps.
impl From<sqlx::Error> for StoreError {
    fn from(e: sqlx::Error) -> StoreError {
        match classify(&e) {
            Some(kind) => StoreError::unavailable(kind, e),
            None => StoreError::Db(e),
        }
    }
}

/// The kind of a database error a retry can mend, `None` for the others.
fn classify(e: &sqlx::Error) -> Option<Unavailable> {
    use sqlx::Error as E;
    match e {
        E::Database(d) => {
            if let Some(s) = d.try_downcast_ref::<sqlx::sqlite::SqliteError>() {
                sqlite_kind(sqlx::error::DatabaseError::code(s)?.parse().ok()?)
            } else if let Some(p) = d.try_downcast_ref::<sqlx::postgres::PgDatabaseError>() {
                postgres_kind(p.code())
            } else {
                None
            }
        }
        E::Io(_) | E::Tls(_) | E::Protocol(_) | E::PoolClosed => Some(Unavailable::Unreachable),
        E::PoolTimedOut => Some(Unavailable::Timeout),
        E::WorkerCrashed => Some(Unavailable::Storage),
        _ => None,
    }
}

/// SQLite's (extended) result codes, by their primary code
/// (<https://sqlite.org/rescode.html>). Corruption (11) and "not a database" (26) are
/// not retried: they need a person.
fn sqlite_kind(extended: i64) -> Option<Unavailable> {
    match extended & 0xff {
        5 | 6 | 15 => Some(Unavailable::Busy), // BUSY, LOCKED, PROTOCOL
        13 => Some(Unavailable::Full),         // FULL
        8 | 10 | 14 => Some(Unavailable::Storage), // READONLY, IOERR, CANTOPEN
        _ => None,
    }
}

/// PostgreSQL's SQLSTATE codes (<https://www.postgresql.org/docs/current/errcodes-appendix.html>).
fn postgres_kind(code: &str) -> Option<Unavailable> {
    match code {
        // lock_not_available (lock_timeout), serialization_failure, deadlock_detected
        "55P03" | "40001" | "40P01" => Some(Unavailable::Busy),
        // query_canceled (statement_timeout)
        "57014" => Some(Unavailable::Timeout),
        // disk_full, out_of_memory
        "53100" | "53200" => Some(Unavailable::Full),
        // too_many_connections; admin_shutdown, crash_shutdown, cannot_connect_now;
        // idle_in_transaction_session_timeout
        "53300" | "57P01" | "57P02" | "57P03" | "25P03" => Some(Unavailable::Unreachable),
        _ if code.starts_with("08") => Some(Unavailable::Unreachable), // connection exception
        _ if code.starts_with("58") => Some(Unavailable::Storage),     // system error (I/O)
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn result_codes_sort_into_kinds() {
        assert_eq!(sqlite_kind(13), Some(Unavailable::Full));
        assert_eq!(sqlite_kind(5), Some(Unavailable::Busy));
        // SQLITE_BUSY_SNAPSHOT, SQLITE_IOERR_WRITE, SQLITE_READONLY_DBMOVED
        assert_eq!(sqlite_kind(517), Some(Unavailable::Busy));
        assert_eq!(sqlite_kind(778), Some(Unavailable::Storage));
        assert_eq!(sqlite_kind(1032), Some(Unavailable::Storage));
        // SQLITE_CORRUPT, SQLITE_NOTADB, SQLITE_CONSTRAINT_UNIQUE
        assert_eq!(sqlite_kind(11), None);
        assert_eq!(sqlite_kind(26), None);
        assert_eq!(sqlite_kind(2067), None);
        assert_eq!(postgres_kind("57014"), Some(Unavailable::Timeout));
        assert_eq!(postgres_kind("08006"), Some(Unavailable::Unreachable));
        assert_eq!(postgres_kind("53100"), Some(Unavailable::Full));
        assert_eq!(postgres_kind("23505"), None);
        assert_eq!(postgres_kind("42P01"), None);
        assert_eq!(
            classify(&sqlx::Error::PoolTimedOut),
            Some(Unavailable::Timeout)
        );
        assert_eq!(classify(&sqlx::Error::RowNotFound), None);
    }
}
