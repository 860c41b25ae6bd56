//! Persistence: base persons, calibrations (each with its own generated model) and
//! finished sessions, in SQLite (the embedded default, [`sqlite`]) or PostgreSQL (for
//! several replicas on one database, [`postgres`]), chosen by the database URL. The
//! queries are written once ([`conn`]); each backend brings its pools, its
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
//! Session records are pruned to a [`Retention`] (age and number) by a task of the store.
mod conn;
mod error;
pub mod postgres;
mod records;
mod schema;
pub mod sqlite;

pub use error::{StoreError, Unavailable};
pub use records::{
    BasePersonRow, BasePersonSummary, CalibrationMode, CalibrationRow, CalibrationSummary,
    NewCalibration, UsedBasePerson,
};

use crate::clock::now_rfc3339;
use crate::estimation::user_model::MIN_HAND_SIZE_GAP_CM;
use crate::estimation::{BasePerson, FitDiagnostics};
use conn::{Lease, Row};
use std::sync::{Arc, Mutex, Weak};
use std::time::{Duration, Instant, SystemTime};
use tokio_util::sync::CancellationToken;

/// Longest any store operation takes, waiting for a connection or a lock included;
/// past it the operation is abandoned (its transaction rolled back) and answered
/// `Unavailable::Timeout`. A request timeout should be longer.
pub const OPERATION_DEADLINE: Duration = Duration::from_secs(8);
/// Longest the readiness check waits for the database to answer a read.
pub const PING_DEADLINE: Duration = Duration::from_secs(2);
/// Longest the readiness check's write probe may take.
pub const PROBE_DEADLINE: Duration = Duration::from_millis(1500);
/// A write probe that failed is not tried again sooner than this.
const PROBE_EVERY: Duration = Duration::from_secs(1);
/// Bytes the probe writes: more than a calibration, so a disk with room for the probe
/// has room for the writes clients make.
const PROBE_BYTES: usize = 64 * 1024;
/// How often session records are pruned to the retention.
const PRUNE_EVERY: Duration = Duration::from_secs(60);
/// Rows deleted per transaction when pruning, so the write lock is held briefly.
const PRUNE_BATCH: i64 = 5000;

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
}

/// The database; cheap to clone (everything is shared).
#[derive(Clone)]
pub struct Store {
    inner: Arc<Inner>,
}

struct Inner {
    backend: Backend,
    health: Health,
    retention: Retention,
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

/// Whether writes succeed, as the last writes found.
#[derive(Default)]
struct Health {
    /// Set by a write that failed for a reason a retry can mend; cleared only by the
    /// readiness check's probe: on a nearly full disk small writes (a session record)
    /// may succeed while a calibration does not, and must not make the server ready.
    failing: Mutex<Option<Unavailable>>,
    /// When the last write probe ran and what it found.
    probe: tokio::sync::Mutex<Option<(Instant, Option<Unavailable>)>>,
}

impl Health {
    fn failing(&self) -> Option<Unavailable> {
        *self.failing.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// A write failed; when a retry can mend it, the server is unready until a probe
    /// succeeds.
    fn write_failed(&self, e: &StoreError) {
        let Some(kind) = e.unavailable_kind() else {
            return;
        };
        let mut failing = self.failing.lock().unwrap_or_else(|p| p.into_inner());
        if failing.is_none() {
            tracing::error!(
                error = %crate::service::error::chain(e),
                "writes to the database fail; the server reports itself unready until a write probe succeeds"
            );
        }
        *failing = Some(kind);
    }

    fn probe_succeeded(&self) {
        let mut failing = self.failing.lock().unwrap_or_else(|p| p.into_inner());
        if failing.take().is_some() {
            tracing::info!("writes to the database succeed again");
        }
    }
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

fn is_unique_violation(e: &sqlx::Error) -> bool {
    matches!(e, sqlx::Error::Database(d) if d.is_unique_violation())
}

/// A unique violation on a base person's name is a duplicate name; other errors are
/// sorted as usual.
fn name_taken(name: &str) -> impl FnOnce(sqlx::Error) -> StoreError + '_ {
    move |e| {
        if is_unique_violation(&e) {
            StoreError::DuplicateName(name.to_string())
        } else {
            StoreError::from(e)
        }
    }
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
                stop: CancellationToken::new(),
            }),
        };
        tokio::spawn(prune_periodically(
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

    /// Why writes are failing, as the last failed write found, until the readiness
    /// probe succeeds; `None` while they succeed (for a metric or a status page).
    pub fn writes_failing(&self) -> Option<Unavailable> {
        self.inner.health.failing()
    }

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

    // ----- base persons -----

    pub async fn count_base_persons(&self) -> Result<usize, StoreError> {
        self.read(async |c| {
            let n: i64 = c
                .query("SELECT COUNT(*) AS n FROM base_persons")
                .fetch_one()
                .await?
                .get("n")?;
            Ok(n as usize)
        })
        .await
    }

    /// Checks name and hand size against every base person but `except`.
    async fn check_unique(
        c: &mut Lease,
        profile: &BasePerson,
        except: Option<&str>,
    ) -> Result<(), StoreError> {
        let except = except.unwrap_or("");
        let same_name = c
            .query("SELECT id FROM base_persons WHERE name = $1 AND id <> $2")
            .bind(profile.name.as_str())
            .bind(except)
            .fetch_optional()
            .await?;
        if same_name.is_some() {
            return Err(StoreError::DuplicateName(profile.name.clone()));
        }
        let same_size = c
            .query(
                "SELECT name, hand_size_cm FROM base_persons WHERE abs(hand_size_cm - $1) < $2 AND id <> $3",
            )
            .bind(profile.hand_size_cm)
            .bind(MIN_HAND_SIZE_GAP_CM)
            .bind(except)
            .fetch_optional()
            .await?;
        if let Some(r) = same_size {
            return Err(StoreError::DuplicateHandSize {
                name: r.get("name")?,
                hand_size_cm: r.get("hand_size_cm")?,
            });
        }
        Ok(())
    }

    /// Stores new base persons, all or none.
    pub async fn insert_base_persons(
        &self,
        items: &[(BasePerson, Option<FitDiagnostics>)],
    ) -> Result<Vec<BasePersonRow>, StoreError> {
        self.write(Lock::BasePersons, async |c| {
            Self::insert_rows(c, items).await
        })
        .await
    }

    /// True once the database has held a base person (kept by the `settings` table;
    /// deleting every base person does not reset it).
    pub async fn has_held_base_persons(&self) -> Result<bool, StoreError> {
        self.read(async |c| Self::held(c).await).await
    }

    async fn held(c: &mut Lease) -> Result<bool, StoreError> {
        Ok(
            c.query("SELECT held_base_persons FROM settings WHERE id = 1")
                .fetch_one()
                .await?
                .get("held_base_persons")?,
        )
    }

    /// Stores the bundled base persons, all or none, only if the database has never
    /// held a base person; checked in the same transaction as the insert, which marks
    /// it as having held some. `None`: it had, nothing was stored.
    pub async fn insert_default_base_persons(
        &self,
        items: &[(BasePerson, Option<FitDiagnostics>)],
    ) -> Result<Option<Vec<BasePersonRow>>, StoreError> {
        self.write(Lock::BasePersons, async |c| {
            if Self::held(c).await? {
                return Ok(None);
            }
            Ok(Some(Self::insert_rows(c, items).await?))
        })
        .await
    }

    async fn insert_rows(
        c: &mut Lease,
        items: &[(BasePerson, Option<FitDiagnostics>)],
    ) -> Result<Vec<BasePersonRow>, StoreError> {
        let mut rows = Vec::with_capacity(items.len());
        for (profile, diagnostics) in items {
            Self::check_unique(c, profile, None).await?;
            let row = BasePersonRow {
                id: uuid::Uuid::new_v4().to_string(),
                name: profile.name.clone(),
                hand_size_cm: profile.hand_size_cm,
                motions: profile.motions.keys().cloned().collect(),
                profile: profile.clone(),
                diagnostics: diagnostics.clone(),
                created_at: now_rfc3339(),
                updated_at: now_rfc3339(),
            };
            c.query(
                "INSERT INTO base_persons (id, name, hand_size_cm, motions, profile, diagnostics, created_at, updated_at) VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
            )
            .bind(row.id.as_str())
            .bind(row.name.as_str())
            .bind(row.hand_size_cm)
            .bind(to_json(&row.motions))
            .bind(to_json(&row.profile))
            .bind(row.diagnostics.as_ref().map(to_json))
            .bind(row.created_at.as_str())
            .bind(row.updated_at.as_str())
            .execute()
            .await
            .map_err(name_taken(&row.name))?;
            rows.push(row);
        }
        Ok(rows)
    }

    pub async fn insert_base_person(
        &self,
        profile: BasePerson,
        diagnostics: Option<FitDiagnostics>,
    ) -> Result<BasePersonRow, StoreError> {
        let mut rows = self.insert_base_persons(&[(profile, diagnostics)]).await?;
        Ok(rows.remove(0))
    }

    /// Replaces a base person's profile; `None` when there is no such id.
    pub async fn replace_base_person(
        &self,
        id: &str,
        profile: BasePerson,
        diagnostics: Option<FitDiagnostics>,
    ) -> Result<Option<BasePersonRow>, StoreError> {
        self.write(Lock::BasePersons, async |c| {
            let found = c
                .query("SELECT created_at FROM base_persons WHERE id = $1")
                .bind(id)
                .fetch_optional()
                .await?;
            let Some(found) = found else {
                return Ok(None);
            };
            Self::check_unique(c, &profile, Some(id)).await?;
            let row = BasePersonRow {
                id: id.to_string(),
                name: profile.name.clone(),
                hand_size_cm: profile.hand_size_cm,
                motions: profile.motions.keys().cloned().collect(),
                profile,
                diagnostics,
                created_at: found.get("created_at")?,
                updated_at: now_rfc3339(),
            };
            c.query(
                "UPDATE base_persons SET name = $1, hand_size_cm = $2, motions = $3, profile = $4, diagnostics = $5, updated_at = $6 WHERE id = $7",
            )
            .bind(row.name.as_str())
            .bind(row.hand_size_cm)
            .bind(to_json(&row.motions))
            .bind(to_json(&row.profile))
            .bind(row.diagnostics.as_ref().map(to_json))
            .bind(row.updated_at.as_str())
            .bind(id)
            .execute()
            .await
            .map_err(name_taken(&row.name))?;
            Ok(Some(row))
        })
        .await
    }

    /// True when a base person was deleted.
    pub async fn delete_base_person(&self, id: &str) -> Result<bool, StoreError> {
        self.write(Lock::BasePersons, async |c| {
            let n = c
                .query("DELETE FROM base_persons WHERE id = $1")
                .bind(id)
                .execute()
                .await?;
            Ok(n > 0)
        })
        .await
    }

    /// The version of the set of base persons: it changes with every write to them, by
    /// any server on this database (triggers of SQLite's migration 0003 and of
    /// PostgreSQL's 0001). One read of one row.
    pub async fn base_persons_version(&self) -> Result<i64, StoreError> {
        self.read(async |c| {
            Ok(
                c.query("SELECT base_persons_version FROM settings WHERE id = 1")
                    .fetch_one()
                    .await?
                    .get("base_persons_version")?,
            )
        })
        .await
    }

    /// A new name for a base person, its profile's name with it; `None` when there is
    /// no such id. The profile's numbers and the fit diagnostics are kept as they are.
    pub async fn rename_base_person(&self, id: &str, name: &str) -> Result<Option<()>, StoreError> {
        self.write(Lock::BasePersons, async |c| {
            let found = c
                .query("SELECT profile FROM base_persons WHERE id = $1")
                .bind(id)
                .fetch_optional()
                .await?;
            let Some(found) = found else {
                return Ok(None);
            };
            let text: String = found.get("profile")?;
            let mut profile: BasePerson = from_json("base person", id, &text)?;
            profile.name = name.to_string();
            let taken = c
                .query("SELECT id FROM base_persons WHERE name = $1 AND id <> $2")
                .bind(name)
                .bind(id)
                .fetch_optional()
                .await?;
            if taken.is_some() {
                return Err(StoreError::DuplicateName(name.to_string()));
            }
            c.query(
                "UPDATE base_persons SET name = $1, profile = $2, updated_at = $3 WHERE id = $4",
            )
            .bind(name)
            .bind(to_json(&profile))
            .bind(now_rfc3339())
            .bind(id)
            .execute()
            .await
            .map_err(name_taken(name))?;
            Ok(Some(()))
        })
        .await
    }

    pub async fn list_base_persons(&self) -> Result<Vec<BasePersonSummary>, StoreError> {
        let rows = self
            .read(async |c| {
                Ok(c
                    .query(
                        "SELECT id, name, hand_size_cm, motions, created_at FROM base_persons ORDER BY hand_size_cm, id",
                    )
                    .fetch_all()
                    .await?)
            })
            .await?;
        rows.iter()
            .map(|r| {
                let id: String = r.get("id")?;
                let motions: String = r.get("motions")?;
                Ok(BasePersonSummary {
                    motions: from_json("base person", &id, &motions)?,
                    name: r.get("name")?,
                    hand_size_cm: r.get("hand_size_cm")?,
                    created_at: r.get("created_at")?,
                    id,
                })
            })
            .collect()
    }

    fn base_person_row(r: &Row) -> Result<BasePersonRow, StoreError> {
        let id: String = r.get("id")?;
        let motions: String = r.get("motions")?;
        let profile: String = r.get("profile")?;
        let diagnostics: Option<String> = r.get("diagnostics")?;
        Ok(BasePersonRow {
            motions: from_json("base person", &id, &motions)?,
            profile: from_json("base person", &id, &profile)?,
            diagnostics: diagnostics
                .map(|d| from_json("base person", &id, &d))
                .transpose()?,
            name: r.get("name")?,
            hand_size_cm: r.get("hand_size_cm")?,
            created_at: r.get("created_at")?,
            updated_at: r.get("updated_at")?,
            id,
        })
    }

    const BASE_PERSON_COLUMNS: &str =
        "id, name, hand_size_cm, motions, profile, diagnostics, created_at, updated_at";

    pub async fn get_base_person(&self, id: &str) -> Result<Option<BasePersonRow>, StoreError> {
        let sql = format!(
            "SELECT {} FROM base_persons WHERE id = $1",
            Self::BASE_PERSON_COLUMNS
        );
        let row = self
            .read(async |c| Ok(c.query(&sql).bind(id).fetch_optional().await?))
            .await?;
        row.as_ref().map(Self::base_person_row).transpose()
    }

    /// Every base person with its profile, by hand size (the input of user models).
    pub async fn all_base_persons(&self) -> Result<Vec<BasePersonRow>, StoreError> {
        let sql = format!(
            "SELECT {} FROM base_persons ORDER BY hand_size_cm, id",
            Self::BASE_PERSON_COLUMNS
        );
        let rows = self
            .read(async |c| Ok(c.query(&sql).fetch_all().await?))
            .await?;
        rows.iter().map(Self::base_person_row).collect()
    }

    // ----- calibrations -----

    pub async fn insert_calibration(
        &self,
        new: NewCalibration,
    ) -> Result<CalibrationRow, StoreError> {
        let row = CalibrationRow {
            id: uuid::Uuid::new_v4().to_string(),
            user: new.user,
            mode: new.mode,
            hand_size_cm: new.model.hand_size_cm,
            extrapolated: new.model.extrapolated,
            base_persons: new.base_persons,
            model: new.model,
            normalization: new.normalization,
            created_at: now_rfc3339(),
        };
        self.write(Lock::Rows, async |c| {
            c.query(
                "INSERT INTO calibrations (id, \"user\", mode, hand_size_cm, extrapolated, base_persons, model, normalization, created_at) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9)",
            )
            .bind(row.id.as_str())
            .bind(row.user.as_str())
            .bind(to_json(&row.mode))
            .bind(row.hand_size_cm)
            .bind(row.extrapolated)
            .bind(to_json(&row.base_persons))
            .bind(to_json(&row.model))
            .bind(row.normalization.as_ref().map(to_json))
            .bind(row.created_at.as_str())
            .execute()
            .await?;
            Ok(())
        })
        .await?;
        Ok(row)
    }

    pub async fn get_calibration(&self, id: &str) -> Result<Option<CalibrationRow>, StoreError> {
        let row = self
            .read(async |c| {
                Ok(c
                    .query(
                        "SELECT id, \"user\", mode, hand_size_cm, extrapolated, base_persons, model, normalization, created_at FROM calibrations WHERE id = $1",
                    )
                    .bind(id)
                    .fetch_optional()
                    .await?)
            })
            .await?;
        let Some(r) = row else { return Ok(None) };
        let id: String = r.get("id")?;
        let mode: String = r.get("mode")?;
        let base_persons: String = r.get("base_persons")?;
        let model: String = r.get("model")?;
        let normalization: Option<String> = r.get("normalization")?;
        Ok(Some(CalibrationRow {
            mode: from_json("calibration", &id, &mode)?,
            base_persons: from_json("calibration", &id, &base_persons)?,
            model: from_json("calibration", &id, &model)?,
            normalization: normalization
                .map(|n| from_json("calibration", &id, &n))
                .transpose()?,
            user: r.get("user")?,
            hand_size_cm: r.get("hand_size_cm")?,
            extrapolated: r.get("extrapolated")?,
            created_at: r.get("created_at")?,
            id,
        }))
    }

    /// Newest first; `user` filters.
    pub async fn list_calibrations(
        &self,
        user: Option<&str>,
        limit: usize,
    ) -> Result<Vec<CalibrationSummary>, StoreError> {
        let limit = i64::try_from(limit).unwrap_or(i64::MAX);
        let rows = self
            .read(async |c| {
                Ok(c
                    .query(
                        "SELECT id, \"user\", mode, hand_size_cm, extrapolated, normalization IS NOT NULL AS raw_frames, created_at FROM calibrations WHERE ($1 IS NULL OR \"user\" = $1) ORDER BY created_at DESC, id LIMIT $2",
                    )
                    .bind(user)
                    .bind(limit)
                    .fetch_all()
                    .await?)
            })
            .await?;
        rows.iter()
            .map(|r| {
                let id: String = r.get("id")?;
                let mode: String = r.get("mode")?;
                Ok(CalibrationSummary {
                    mode: from_json("calibration", &id, &mode)?,
                    user: r.get("user")?,
                    hand_size_cm: r.get("hand_size_cm")?,
                    extrapolated: r.get("extrapolated")?,
                    raw_frames: r.get("raw_frames")?,
                    created_at: r.get("created_at")?,
                    id,
                })
            })
            .collect()
    }

    pub async fn delete_calibration(&self, id: &str) -> Result<bool, StoreError> {
        self.write(Lock::Rows, async |c| {
            let n = c
                .query("DELETE FROM calibrations WHERE id = $1")
                .bind(id)
                .execute()
                .await?;
            Ok(n > 0)
        })
        .await
    }

    /// True when a calibration with this id is stored (one read of the primary key's
    /// index), so a server can check a calibration it keeps prepared is still there.
    pub async fn calibration_exists(&self, id: &str) -> Result<bool, StoreError> {
        self.read(async |c| {
            Ok(c.query("SELECT id FROM calibrations WHERE id = $1")
                .bind(id)
                .fetch_optional()
                .await?
                .is_some())
        })
        .await
    }

    // ----- sessions -----

    /// Stores a finished session's record. Writing the same record again (a retry
    /// after an answer that was lost) stores it once.
    pub async fn record_session(&self, rec: &SessionRecord) -> Result<(), StoreError> {
        self.write(Lock::Rows, async |c| {
            c.query(
                "INSERT INTO sessions (id, calibration_id, started_at, ended_at, frames, errors, close_code) VALUES ($1, $2, $3, $4, $5, $6, $7) ON CONFLICT (id) DO NOTHING",
            )
            .bind(rec.id.as_str())
            .bind(rec.calibration_id.as_str())
            .bind(rec.started_at.as_str())
            .bind(rec.ended_at.as_str())
            .bind(i64::try_from(rec.frames).unwrap_or(i64::MAX))
            .bind(i64::try_from(rec.errors).unwrap_or(i64::MAX))
            .bind(rec.close_code.map(i64::from))
            .execute()
            .await?;
            Ok(())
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
                        "SELECT id, calibration_id, started_at, ended_at, frames, errors, close_code FROM sessions ORDER BY ended_at DESC, id LIMIT $1",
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
        let Retention { max_age, max_rows } = self.inner.retention;
        let cutoff = SystemTime::now()
            .checked_sub(max_age)
            .filter(|t| *t > SystemTime::UNIX_EPOCH)
            .map(|t| humantime::format_rfc3339_millis(t).to_string());
        let mut deleted = 0;
        if let Some(cutoff) = cutoff {
            loop {
                let n = self
                    .write(Lock::Rows, async |c| {
                        Ok(c.query(
                            "DELETE FROM sessions WHERE id IN (SELECT id FROM sessions WHERE ended_at < $1 ORDER BY ended_at LIMIT $2)",
                        )
                        .bind(cutoff.as_str())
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
        }
        // The oldest record kept: the `max_rows`-th newest.
        let keep = i64::try_from(max_rows.max(1) - 1).unwrap_or(i64::MAX);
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

/// The readiness check's write probe failed less than a second ago.
#[derive(Debug, thiserror::Error)]
#[error("the last write probe failed")]
struct ProbeFailed;

/// Prunes session records every [`PRUNE_EVERY`], the first time at once, until the
/// store is closed or dropped.
async fn prune_periodically(store: Weak<Inner>, stop: CancellationToken) {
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
            tracing::warn!(error = %crate::service::error::chain(&e), "session records could not be pruned; trying again later");
        }
    }
}

#[cfg(test)]
mod tests {
    use sqlx::sqlite::SqlitePoolOptions;

    const INIT: &str = include_str!("../../migrations/sqlite/0001_init.sql");
    const ONCE: &str = include_str!("../../migrations/sqlite/0002_default_profiles_once.sql");

    async fn memory() -> sqlx::SqlitePool {
        SqlitePoolOptions::new()
            .max_connections(1)
            .connect("sqlite::memory:")
            .await
            .unwrap()
    }

    async fn held(db: &sqlx::SqlitePool) -> i64 {
        sqlx::query_scalar("SELECT held_base_persons FROM settings")
            .fetch_one(db)
            .await
            .unwrap()
    }

    async fn insert(db: &sqlx::SqlitePool, id: &str) {
        sqlx::query("INSERT INTO base_persons VALUES (?, ?, 18.0, '[]', '{}', NULL, 't', 't')")
            .bind(id)
            .bind(id)
            .execute(db)
            .await
            .unwrap();
    }

    #[tokio::test]
    async fn a_database_remembers_it_has_held_base_persons() {
        let db = memory().await;
        sqlx::raw_sql(INIT).execute(&db).await.unwrap();
        sqlx::raw_sql(ONCE).execute(&db).await.unwrap();
        assert_eq!(held(&db).await, 0, "a new database has held none");
        insert(&db, "a").await;
        assert_eq!(held(&db).await, 1, "the first insert marks it");
        sqlx::query("DELETE FROM base_persons")
            .execute(&db)
            .await
            .unwrap();
        assert_eq!(held(&db).await, 1, "deleting them all does not unmark it");
    }

    #[tokio::test]
    async fn a_database_in_use_before_the_migration_is_marked_by_it() {
        let db = memory().await;
        sqlx::raw_sql(INIT).execute(&db).await.unwrap();
        insert(&db, "a").await;
        sqlx::raw_sql(ONCE).execute(&db).await.unwrap();
        assert_eq!(held(&db).await, 1);

        // Calibrations but no base persons left: they were made from some.
        let db = memory().await;
        sqlx::raw_sql(INIT).execute(&db).await.unwrap();
        sqlx::query(
            "INSERT INTO calibrations VALUES ('c', 'u', '\"personalized\"', 18.0, 0, '[]', '{}', NULL, 't')",
        )
        .execute(&db)
        .await
        .unwrap();
        sqlx::raw_sql(ONCE).execute(&db).await.unwrap();
        assert_eq!(held(&db).await, 1);
    }
}
