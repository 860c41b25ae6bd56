//! The SQLite backend: WAL, `synchronous=FULL`, every write one `BEGIN IMMEDIATE`
//! transaction on a single writer connection (so writes queue in-process instead of
//! meeting `SQLITE_BUSY`), reads on a small read-only pool beside it.
//!
//! Transactions are begun and ended with plain statements, not sqlx's transaction
//! type: after a failed write (a full disk, say) that type's count of open
//! transactions can stay at one while SQLite has already rolled back, and every later
//! write on the connection is refused. A failed write's connection is closed instead
//! (see `conn`) and the next write opens a fresh one.
use super::conn::{Conn, Lease};
use super::error::{StoreError, Unavailable};
use super::schema;
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePool, SqlitePoolOptions};
use sqlx::{ConnectOptions, Connection};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::Duration;

/// How long a write waits for a lock held by another process before it is answered
/// `503` (`Retry-After: 1`).
pub const BUSY_TIMEOUT: Duration = Duration::from_secs(5);
const READERS: u32 = 4;
/// The database's tables and views, for [`schema::inspect`].
const TABLES: &str = "SELECT name FROM sqlite_master WHERE type IN ('table', 'view') AND name NOT LIKE 'sqlite\\_%' ESCAPE '\\' ORDER BY name";

pub(super) static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("migrations/sqlite");

pub(super) struct SqliteBackend {
    writer: SqlitePool,
    reader: SqlitePool,
    file: PathBuf,
    /// Device and inode of the file as opened, to notice it removed or replaced.
    identity: Option<(u64, u64)>,
}

fn identity(file: &Path) -> Option<(u64, u64)> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        std::fs::metadata(file).ok().map(|m| (m.dev(), m.ino()))
    }
    #[cfg(not(unix))]
    {
        let _ = file;
        None
    }
}

/// The file was removed or replaced while the server ran.
#[derive(Debug, thiserror::Error)]
#[error(
    "database file {0} was removed or replaced while the server ran; writes are refused until it is back (or the server restarted)"
)]
struct FileReplaced(String);

impl SqliteBackend {
    /// Opens (creating if missing) and migrates the database file of `url`. A file
    /// that holds another application's tables is refused before anything is written
    /// to it (not even its journal mode).
    pub async fn open(url: &str) -> Result<SqliteBackend, StoreError> {
        let base = SqliteConnectOptions::from_str(url).map_err(|source| StoreError::Open {
            what: format!("database {url}"),
            source,
        })?;
        let file = base.get_filename().to_path_buf();
        let what = format!("database file {}", file.display());
        if let Some(folder) = file.parent().filter(|f| !f.as_os_str().is_empty())
            && matches!(folder.try_exists(), Ok(false))
        {
            return Err(StoreError::NoFolder {
                what,
                folder: folder.display().to_string(),
            });
        }
        let open_err = |source| StoreError::Open {
            what: what.clone(),
            source,
        };
        if file.exists() {
            let mut conn = base
                .clone()
                .read_only(true)
                .connect()
                .await
                .map_err(open_err)?;
            let found = schema::inspect::<sqlx::Sqlite>(&mut conn, TABLES, &MIGRATOR)
                .await
                .map_err(open_err);
            let _ = conn.close().await;
            if let Some(found) = found? {
                return Err(StoreError::Foreign { what, found });
            }
        }
        let options = base
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(sqlx::sqlite::SqliteSynchronous::Full)
            .busy_timeout(BUSY_TIMEOUT)
            .foreign_keys(true);
        {
            let mut first = options
                .clone()
                .create_if_missing(true)
                .connect()
                .await
                .map_err(open_err)?;
            let migrated = MIGRATOR.run(&mut first).await;
            let _ = first.close().await;
            migrated.map_err(|source| StoreError::Migrate {
                what: what.clone(),
                source,
            })?;
        }
        // From here on the file must exist: a connection reopened after a failure never
        // creates an empty database in place of a vanished one.
        let writer = SqlitePoolOptions::new()
            .max_connections(1)
            .min_connections(1)
            .acquire_timeout(super::OPERATION_DEADLINE)
            .connect_with(options.clone())
            .await
            .map_err(open_err)?;
        let reader = SqlitePoolOptions::new()
            .max_connections(READERS)
            .acquire_timeout(super::OPERATION_DEADLINE)
            .connect_with(options.read_only(true))
            .await
            .map_err(open_err)?;
        Ok(SqliteBackend {
            identity: identity(&file),
            writer,
            reader,
            file,
        })
    }

    pub fn what(&self) -> String {
        format!("database file {}", self.file.display())
    }

    /// Refuses when the file at the path is not the one opened (removed, or replaced
    /// by another): writes would go to a file nobody will read again.
    pub fn check_file(&self) -> Result<(), StoreError> {
        if self.identity.is_some() && identity(&self.file) != self.identity {
            return Err(StoreError::unavailable(
                Unavailable::Storage,
                FileReplaced(self.file.display().to_string()),
            ));
        }
        Ok(())
    }

    /// The writer connection, a transaction begun on it (`BEGIN IMMEDIATE` takes the
    /// write lock at once: a deferred transaction that upgrades from read to write
    /// fails with `SQLITE_BUSY` without waiting).
    pub async fn begin(&self) -> Result<Lease, StoreError> {
        self.check_file()?;
        // Waiting that long for the one writer means others' writes hold it.
        let writer = self.writer.acquire().await.map_err(|e| match e {
            sqlx::Error::PoolTimedOut => StoreError::unavailable(Unavailable::Busy, e),
            e => e.into(),
        })?;
        let mut lease = Lease::new(Conn::Sqlite(writer));
        lease.query("BEGIN IMMEDIATE").execute().await?;
        Ok(lease)
    }

    pub async fn reader(&self) -> Result<Lease, StoreError> {
        Ok(Lease::new(Conn::Sqlite(self.reader.acquire().await?)))
    }

    /// Closes both pools (checkpointing the WAL as the last connection goes).
    pub async fn close(&self) {
        self.reader.close().await;
        self.writer.close().await;
    }
}
