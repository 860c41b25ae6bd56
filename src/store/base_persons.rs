//! Base persons: their profiles, fit diagnostics and names, the checks of name and hand
//! size made in the same transaction as the write, and whether the database has ever
//! held one (so bundled profiles are loaded once).
use super::audit::Audit;
use super::conn::{Lease, Row};
use super::idempotency::{Answering, answer_in};
use super::{BasePersonRow, BasePersonSummary, Lock, Store, StoreError, from_json, to_json};
use crate::clock::now_rfc3339;
use crate::estimation::user_model::MIN_HAND_SIZE_GAP_CM;
use crate::estimation::{BasePerson, FitDiagnostics};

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

impl Store {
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

    /// One base person, with its audit entry in the same transaction.
    pub async fn insert_base_person(
        &self,
        profile: BasePerson,
        diagnostics: Option<FitDiagnostics>,
        audit: &Audit,
        answering: Option<Answering<'_, BasePersonRow>>,
    ) -> Result<BasePersonRow, StoreError> {
        self.write(Lock::BasePersons, async |c| {
            let mut rows = Self::insert_rows(c, &[(profile, diagnostics)]).await?;
            let row = rows.remove(0);
            audit.write_in(c, Some(&row.id)).await?;
            answer_in(c, answering, &row).await?;
            Ok(row)
        })
        .await
    }

    /// Replaces a base person's profile; `None` when there is no such id.
    pub async fn replace_base_person(
        &self,
        id: &str,
        profile: BasePerson,
        diagnostics: Option<FitDiagnostics>,
        audit: &Audit,
        answering: Option<Answering<'_, BasePersonRow>>,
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
            audit.write_in(c, None).await?;
            answer_in(c, answering, &row).await?;
            Ok(Some(row))
        })
        .await
    }

    /// True when a base person was deleted.
    pub async fn delete_base_person(&self, id: &str, audit: &Audit) -> Result<bool, StoreError> {
        self.write(Lock::BasePersons, async |c| {
            let n = c
                .query("DELETE FROM base_persons WHERE id = $1")
                .bind(id)
                .execute()
                .await?;
            if n > 0 {
                audit.write_in(c, None).await?;
            }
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
    pub async fn rename_base_person(
        &self,
        id: &str,
        name: &str,
        audit: &Audit,
    ) -> Result<Option<()>, StoreError> {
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
            audit.write_in(c, None).await?;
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
