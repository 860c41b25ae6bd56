//! SQLite persistence: base persons, calibrations (each with its own generated model)
//! and finished sessions. WAL, `synchronous=FULL`, writes begun `IMMEDIATE`.
//!
//! Two pools share one file: a single-connection writer (so writes queue in-process
//! instead of meeting `SQLITE_BUSY`) and a small read-only pool (WAL lets readers run
//! beside the writer). Every write is one `BEGIN IMMEDIATE` transaction, committed
//! before the caller answers, so an acknowledged write survives a crash.
mod cache;
mod records;

pub use cache::ModelCache;
pub use records::{
    BasePersonRow, BasePersonSummary, CalibrationMode, CalibrationRow, CalibrationSummary,
    NewCalibration, UsedBasePerson,
};

use crate::estimation::{BasePerson, EstimationError, FitDiagnostics, Model, Normalization};
use sqlx::Row;
use sqlx::sqlite::{
    SqliteConnectOptions, SqliteJournalMode, SqlitePool, SqlitePoolOptions, SqliteRow,
    SqliteSynchronous,
};
use std::str::FromStr;
use std::time::Duration;

/// Two hand sizes closer than this are the same size: hand sizes are measured to the
/// millimetre, and a personalized model divides by their difference (eq 3.5;
/// METHOD.md section 9 leaves equal sizes open: we refuse the second one at upload).
pub const MIN_HAND_SIZE_GAP_CM: f64 = 0.05;

/// How long a connection waits for a lock held by another process before giving up.
const BUSY_TIMEOUT: Duration = Duration::from_secs(5);
const READERS: u32 = 4;

#[derive(Clone)]
pub struct Store {
    writer: SqlitePool,
    reader: SqlitePool,
}

/// What a streaming session or the estimate route needs of a calibration.
pub struct LoadedCalibration {
    pub id: String,
    pub user: String,
    pub model: Model,
    /// `Some`: the client sends raw frames and they are normalized with this.
    pub normalization: Option<Normalization>,
}

/// One finished WebSocket session.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SessionRecord {
    pub id: String,
    pub calibration_id: String,
    /// RFC 3339.
    pub started_at: String,
    pub ended_at: String,
    pub frames: u64,
    pub errors: u64,
    pub close_code: Option<u16>,
}

/// The one error type of the store. `DuplicateName`/`DuplicateHandSize` are the
/// caller's fault (conflicts); the others are faults of the database or its contents.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("cannot open database file {file}")]
    Open {
        file: String,
        #[source]
        source: sqlx::Error,
    },
    #[error("cannot migrate database file {file}")]
    Migrate {
        file: String,
        #[source]
        source: sqlx::migrate::MigrateError,
    },
    #[error("a base person named {0:?} exists already")]
    DuplicateName(String),
    #[error(
        "base person {name:?} has the same hand size ({hand_size_cm} cm); hand sizes of base persons must differ by at least {MIN_HAND_SIZE_GAP_CM} cm"
    )]
    DuplicateHandSize { name: String, hand_size_cm: f64 },
    #[error("database error")]
    Db(#[from] sqlx::Error),
    #[error("stored {what} {id} cannot be read")]
    Corrupt {
        what: &'static str,
        id: String,
        #[source]
        source: serde_json::Error,
    },
    #[error("the stored model of calibration {id} cannot be prepared")]
    Model {
        id: String,
        #[source]
        source: EstimationError,
    },
}

/// Now as RFC 3339 UTC with milliseconds (sorts as text).
pub fn now_rfc3339() -> String {
    humantime::format_rfc3339_millis(std::time::SystemTime::now()).to_string()
}

/// The file a `sqlite:` URL names, for messages.
fn database_file(url: &str) -> String {
    let rest = url
        .strip_prefix("sqlite://")
        .or_else(|| url.strip_prefix("sqlite:"))
        .unwrap_or(url);
    rest.split('?').next().unwrap_or(rest).to_string()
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

impl Store {
    /// Opens (creating if missing) and migrates the database at `database_url`, e.g.
    /// `sqlite://handfit.db`. Errors name the file.
    pub async fn open(database_url: &str) -> Result<Store, StoreError> {
        let file = database_file(database_url);
        let open_err = |source| StoreError::Open {
            file: file.clone(),
            source,
        };
        let options = SqliteConnectOptions::from_str(database_url)
            .map_err(open_err)?
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(SqliteSynchronous::Full)
            .busy_timeout(BUSY_TIMEOUT)
            .foreign_keys(true);
        let writer = SqlitePoolOptions::new()
            .max_connections(1)
            .min_connections(1)
            .acquire_timeout(Duration::from_secs(30))
            .connect_with(options.clone())
            .await
            .map_err(open_err)?;
        sqlx::migrate!()
            .run(&writer)
            .await
            .map_err(|source| StoreError::Migrate {
                file: file.clone(),
                source,
            })?;
        let reader = SqlitePoolOptions::new()
            .max_connections(READERS)
            .acquire_timeout(Duration::from_secs(30))
            .connect_with(options.read_only(true))
            .await
            .map_err(open_err)?;
        Ok(Store { writer, reader })
    }

    /// Closes both pools (checkpointing the WAL as the last connection goes).
    pub async fn close(&self) {
        self.reader.close().await;
        self.writer.close().await;
    }

    /// True when the database answers a query.
    pub async fn ping(&self) -> Result<(), StoreError> {
        sqlx::query("SELECT 1").execute(&self.reader).await?;
        Ok(())
    }

    async fn begin(&self) -> Result<sqlx::Transaction<'static, sqlx::Sqlite>, StoreError> {
        // IMMEDIATE takes the write lock at once: a deferred transaction that upgrades
        // from read to write fails with SQLITE_BUSY without waiting.
        Ok(self.writer.begin_with("BEGIN IMMEDIATE").await?)
    }

    // ----- base persons -----

    pub async fn count_base_persons(&self) -> Result<usize, StoreError> {
        let n: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM base_persons")
            .fetch_one(&self.reader)
            .await?;
        Ok(n as usize)
    }

    /// Checks name and hand size against every base person but `except`.
    async fn check_unique(
        tx: &mut sqlx::SqliteConnection,
        profile: &BasePerson,
        except: Option<&str>,
    ) -> Result<(), StoreError> {
        let except = except.unwrap_or("");
        let same_name: Option<String> =
            sqlx::query_scalar("SELECT id FROM base_persons WHERE name = ? AND id <> ?")
                .bind(&profile.name)
                .bind(except)
                .fetch_optional(&mut *tx)
                .await?;
        if same_name.is_some() {
            return Err(StoreError::DuplicateName(profile.name.clone()));
        }
        let same_size: Option<(String, f64)> = sqlx::query_as(
            "SELECT name, hand_size_cm FROM base_persons WHERE abs(hand_size_cm - ?) < ? AND id <> ?",
        )
        .bind(profile.hand_size_cm)
        .bind(MIN_HAND_SIZE_GAP_CM)
        .bind(except)
        .fetch_optional(&mut *tx)
        .await?;
        if let Some((name, hand_size_cm)) = same_size {
            return Err(StoreError::DuplicateHandSize { name, hand_size_cm });
        }
        Ok(())
    }

    /// Stores new base persons, all or none.
    pub async fn insert_base_persons(
        &self,
        items: &[(BasePerson, Option<FitDiagnostics>)],
    ) -> Result<Vec<BasePersonRow>, StoreError> {
        let mut tx = self.begin().await?;
        let rows = Self::insert_rows(&mut tx, items).await?;
        tx.commit().await?;
        Ok(rows)
    }

    /// True once the database has held a base person (kept by the `settings` table of
    /// migration 0002; deleting every base person does not reset it).
    pub async fn has_held_base_persons(&self) -> Result<bool, StoreError> {
        let held: i64 = sqlx::query_scalar("SELECT held_base_persons FROM settings WHERE id = 1")
            .fetch_one(&self.reader)
            .await?;
        Ok(held != 0)
    }

    /// Stores the bundled base persons, all or none, only if the database has never
    /// held a base person; checked in the same transaction as the insert, which marks
    /// it as having held some. `None`: it had, nothing was stored.
    pub async fn insert_default_base_persons(
        &self,
        items: &[(BasePerson, Option<FitDiagnostics>)],
    ) -> Result<Option<Vec<BasePersonRow>>, StoreError> {
        let mut tx = self.begin().await?;
        let held: i64 = sqlx::query_scalar("SELECT held_base_persons FROM settings WHERE id = 1")
            .fetch_one(&mut *tx)
            .await?;
        if held != 0 {
            return Ok(None);
        }
        let rows = Self::insert_rows(&mut tx, items).await?;
        tx.commit().await?;
        Ok(Some(rows))
    }

    async fn insert_rows(
        tx: &mut sqlx::SqliteConnection,
        items: &[(BasePerson, Option<FitDiagnostics>)],
    ) -> Result<Vec<BasePersonRow>, StoreError> {
        let mut rows = Vec::with_capacity(items.len());
        for (profile, diagnostics) in items {
            Self::check_unique(&mut *tx, profile, None).await?;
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
            sqlx::query(
                "INSERT INTO base_persons (id, name, hand_size_cm, motions, profile, diagnostics, created_at, updated_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            )
            .bind(&row.id)
            .bind(&row.name)
            .bind(row.hand_size_cm)
            .bind(to_json(&row.motions))
            .bind(to_json(&row.profile))
            .bind(row.diagnostics.as_ref().map(to_json))
            .bind(&row.created_at)
            .bind(&row.updated_at)
            .execute(&mut *tx)
            .await
            .map_err(|e| {
                if is_unique_violation(&e) {
                    StoreError::DuplicateName(row.name.clone())
                } else {
                    StoreError::Db(e)
                }
            })?;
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
        let mut tx = self.begin().await?;
        let created_at: Option<String> =
            sqlx::query_scalar("SELECT created_at FROM base_persons WHERE id = ?")
                .bind(id)
                .fetch_optional(&mut *tx)
                .await?;
        let Some(created_at) = created_at else {
            return Ok(None);
        };
        Self::check_unique(&mut tx, &profile, Some(id)).await?;
        let row = BasePersonRow {
            id: id.to_string(),
            name: profile.name.clone(),
            hand_size_cm: profile.hand_size_cm,
            motions: profile.motions.keys().cloned().collect(),
            profile,
            diagnostics,
            created_at,
            updated_at: now_rfc3339(),
        };
        sqlx::query(
            "UPDATE base_persons SET name = ?, hand_size_cm = ?, motions = ?, profile = ?, diagnostics = ?, updated_at = ? WHERE id = ?",
        )
        .bind(&row.name)
        .bind(row.hand_size_cm)
        .bind(to_json(&row.motions))
        .bind(to_json(&row.profile))
        .bind(row.diagnostics.as_ref().map(to_json))
        .bind(&row.updated_at)
        .bind(id)
        .execute(&mut *tx)
        .await
        .map_err(|e| {
            if is_unique_violation(&e) {
                StoreError::DuplicateName(row.name.clone())
            } else {
                StoreError::Db(e)
            }
        })?;
        tx.commit().await?;
        Ok(Some(row))
    }

    /// True when a base person was deleted.
    pub async fn delete_base_person(&self, id: &str) -> Result<bool, StoreError> {
        let mut tx = self.begin().await?;
        let done = sqlx::query("DELETE FROM base_persons WHERE id = ?")
            .bind(id)
            .execute(&mut *tx)
            .await?;
        tx.commit().await?;
        Ok(done.rows_affected() > 0)
    }

    pub async fn list_base_persons(&self) -> Result<Vec<BasePersonSummary>, StoreError> {
        let rows = sqlx::query(
            "SELECT id, name, hand_size_cm, motions, created_at FROM base_persons ORDER BY hand_size_cm, id",
        )
        .fetch_all(&self.reader)
        .await?;
        rows.iter()
            .map(|r| {
                let id: String = r.try_get("id")?;
                let motions: String = r.try_get("motions")?;
                Ok(BasePersonSummary {
                    motions: from_json("base person", &id, &motions)?,
                    name: r.try_get("name")?,
                    hand_size_cm: r.try_get("hand_size_cm")?,
                    created_at: r.try_get("created_at")?,
                    id,
                })
            })
            .collect()
    }

    fn base_person_row(r: &SqliteRow) -> Result<BasePersonRow, StoreError> {
        let id: String = r.try_get("id")?;
        let motions: String = r.try_get("motions")?;
        let profile: String = r.try_get("profile")?;
        let diagnostics: Option<String> = r.try_get("diagnostics")?;
        Ok(BasePersonRow {
            motions: from_json("base person", &id, &motions)?,
            profile: from_json("base person", &id, &profile)?,
            diagnostics: diagnostics
                .map(|d| from_json("base person", &id, &d))
                .transpose()?,
            name: r.try_get("name")?,
            hand_size_cm: r.try_get("hand_size_cm")?,
            created_at: r.try_get("created_at")?,
            updated_at: r.try_get("updated_at")?,
            id,
        })
    }

    pub async fn get_base_person(&self, id: &str) -> Result<Option<BasePersonRow>, StoreError> {
        let row = sqlx::query("SELECT * FROM base_persons WHERE id = ?")
            .bind(id)
            .fetch_optional(&self.reader)
            .await?;
        row.as_ref().map(Self::base_person_row).transpose()
    }

    /// Every base person with its profile, by hand size (the input of user models).
    pub async fn all_base_persons(&self) -> Result<Vec<BasePersonRow>, StoreError> {
        let rows = sqlx::query("SELECT * FROM base_persons ORDER BY hand_size_cm, id")
            .fetch_all(&self.reader)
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
        let mut tx = self.begin().await?;
        sqlx::query(
            "INSERT INTO calibrations (id, user, mode, hand_size_cm, extrapolated, base_persons, model, normalization, created_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
        )
        .bind(&row.id)
        .bind(&row.user)
        .bind(to_json(&row.mode))
        .bind(row.hand_size_cm)
        .bind(row.extrapolated)
        .bind(to_json(&row.base_persons))
        .bind(to_json(&row.model))
        .bind(row.normalization.as_ref().map(to_json))
        .bind(&row.created_at)
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(row)
    }

    pub async fn get_calibration(&self, id: &str) -> Result<Option<CalibrationRow>, StoreError> {
        let row = sqlx::query("SELECT * FROM calibrations WHERE id = ?")
            .bind(id)
            .fetch_optional(&self.reader)
            .await?;
        let Some(r) = row else { return Ok(None) };
        let id: String = r.try_get("id")?;
        let mode: String = r.try_get("mode")?;
        let base_persons: String = r.try_get("base_persons")?;
        let model: String = r.try_get("model")?;
        let normalization: Option<String> = r.try_get("normalization")?;
        Ok(Some(CalibrationRow {
            mode: from_json("calibration", &id, &mode)?,
            base_persons: from_json("calibration", &id, &base_persons)?,
            model: from_json("calibration", &id, &model)?,
            normalization: normalization
                .map(|n| from_json("calibration", &id, &n))
                .transpose()?,
            user: r.try_get("user")?,
            hand_size_cm: r.try_get("hand_size_cm")?,
            extrapolated: r.try_get("extrapolated")?,
            created_at: r.try_get("created_at")?,
            id,
        }))
    }

    /// Newest first; `user` filters.
    pub async fn list_calibrations(
        &self,
        user: Option<&str>,
        limit: usize,
    ) -> Result<Vec<CalibrationSummary>, StoreError> {
        let rows = sqlx::query(
            "SELECT id, user, mode, hand_size_cm, extrapolated, normalization IS NOT NULL AS raw_frames, created_at FROM calibrations WHERE (?1 IS NULL OR user = ?1) ORDER BY created_at DESC, id LIMIT ?2",
        )
        .bind(user)
        .bind(limit as i64)
        .fetch_all(&self.reader)
        .await?;
        rows.iter()
            .map(|r| {
                let id: String = r.try_get("id")?;
                let mode: String = r.try_get("mode")?;
                Ok(CalibrationSummary {
                    mode: from_json("calibration", &id, &mode)?,
                    user: r.try_get("user")?,
                    hand_size_cm: r.try_get("hand_size_cm")?,
                    extrapolated: r.try_get("extrapolated")?,
                    raw_frames: r.try_get("raw_frames")?,
                    created_at: r.try_get("created_at")?,
                    id,
                })
            })
            .collect()
    }

    pub async fn delete_calibration(&self, id: &str) -> Result<bool, StoreError> {
        let mut tx = self.begin().await?;
        let done = sqlx::query("DELETE FROM calibrations WHERE id = ?")
            .bind(id)
            .execute(&mut *tx)
            .await?;
        tx.commit().await?;
        Ok(done.rows_affected() > 0)
    }

    /// A calibration with its model prepared for estimation (see [`ModelCache`]).
    pub async fn load_calibration(
        &self,
        id: &str,
    ) -> Result<Option<LoadedCalibration>, StoreError> {
        let Some(row) = self.get_calibration(id).await? else {
            return Ok(None);
        };
        let model = Model::new(&row.model.motions).map_err(|source| StoreError::Model {
            id: row.id.clone(),
            source,
        })?;
        Ok(Some(LoadedCalibration {
            id: row.id,
            user: row.user,
            model,
            normalization: row.normalization,
        }))
    }

    // ----- sessions -----

    pub async fn record_session(&self, rec: &SessionRecord) -> Result<(), StoreError> {
        let mut tx = self.begin().await?;
        sqlx::query(
            "INSERT INTO sessions (id, calibration_id, started_at, ended_at, frames, errors, close_code) VALUES (?, ?, ?, ?, ?, ?, ?)",
        )
        .bind(&rec.id)
        .bind(&rec.calibration_id)
        .bind(&rec.started_at)
        .bind(&rec.ended_at)
        .bind(i64::try_from(rec.frames).unwrap_or(i64::MAX))
        .bind(i64::try_from(rec.errors).unwrap_or(i64::MAX))
        .bind(rec.close_code.map(i64::from))
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(())
    }

    /// The most recently ended sessions, newest first.
    pub async fn recent_sessions(&self, limit: usize) -> Result<Vec<SessionRecord>, StoreError> {
        let rows = sqlx::query(
            "SELECT id, calibration_id, started_at, ended_at, frames, errors, close_code FROM sessions ORDER BY ended_at DESC, id LIMIT ?",
        )
        .bind(limit as i64)
        .fetch_all(&self.reader)
        .await?;
        rows.iter()
            .map(|r| {
                let frames: i64 = r.try_get("frames")?;
                let errors: i64 = r.try_get("errors")?;
                let close_code: Option<i64> = r.try_get("close_code")?;
                Ok(SessionRecord {
                    id: r.try_get("id")?,
                    calibration_id: r.try_get("calibration_id")?,
                    started_at: r.try_get("started_at")?,
                    ended_at: r.try_get("ended_at")?,
                    frames: frames.max(0) as u64,
                    errors: errors.max(0) as u64,
                    close_code: close_code.and_then(|c| u16::try_from(c).ok()),
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use sqlx::sqlite::SqlitePoolOptions;

    const INIT: &str = include_str!("../../migrations/0001_init.sql");
    const ONCE: &str = include_str!("../../migrations/0002_default_profiles_once.sql");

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
