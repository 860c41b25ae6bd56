//! Calibrations: each user's generated model with the base persons it was made from,
//! listed newest first; a model changed in place (an enrollment) bumps the row's
//! `revision`, which servers compare to know a prepared model is still current.
use super::audit::Audit;
use super::idempotency::{Answering, Sealed, answer_in};
use super::records::Erased;
use super::{
    CalibrationRow, CalibrationSummary, CalibrationUpdate, Lock, NewCalibration, Store, StoreError,
    from_json, to_json,
};
use crate::clock::now_rfc3339;

impl Store {
    pub async fn insert_calibration(
        &self,
        new: NewCalibration,
        audit: &Audit,
        answering: Option<Answering<'_, CalibrationRow>>,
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
            revision: 0,
            owner: new.owner,
        };
        self.write(Lock::Rows, async |c| {
            c.query(
                "INSERT INTO calibrations (id, \"user\", mode, hand_size_cm, extrapolated, base_persons, model, normalization, created_at, owner) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10)",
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
            .bind(row.owner.as_deref())
            .execute()
            .await?;
            audit.write_in(c, Some(&row.id)).await?;
            answer_in(c, answering, &row).await
        })
        .await?;
        Ok(row)
    }

    pub async fn get_calibration(&self, id: &str) -> Result<Option<CalibrationRow>, StoreError> {
        let row = self
            .read(async |c| {
                Ok(c
                    .query(
                        "SELECT id, \"user\", mode, hand_size_cm, extrapolated, base_persons, model, normalization, created_at, revision, owner FROM calibrations WHERE id = $1",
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
            revision: r.get("revision")?,
            owner: r.get("owner")?,
            id,
        }))
    }

    /// Newest first; `user` filters, and `owner` keeps one principal's only.
    pub async fn list_calibrations(
        &self,
        user: Option<&str>,
        owner: Option<&str>,
        limit: usize,
    ) -> Result<Vec<CalibrationSummary>, StoreError> {
        let limit = i64::try_from(limit).unwrap_or(i64::MAX);
        let rows = self
            .read(async |c| {
                Ok(c
                    .query(
                        "SELECT id, \"user\", mode, hand_size_cm, extrapolated, normalization IS NOT NULL AS raw_frames, created_at, owner FROM calibrations WHERE ($1 IS NULL OR \"user\" = $1) AND ($2 IS NULL OR owner = $2) ORDER BY created_at DESC, id LIMIT $3",
                    )
                    .bind(user)
                    .bind(owner)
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
                    owner: r.get("owner")?,
                    id,
                })
            })
            .collect()
    }

    /// Deletes a calibration, with its audit entry; false when there was none.
    pub async fn delete_calibration(&self, id: &str, audit: &Audit) -> Result<bool, StoreError> {
        self.write(Lock::Rows, async |c| {
            let n = c
                .query("DELETE FROM calibrations WHERE id = $1")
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

    /// Deletes a user's calibrations (only `owner`'s, when given) and the records of
    /// their sessions, with the audit entry (whose detail says how much), in one
    /// transaction.
    pub async fn erase_user(
        &self,
        user: &str,
        owner: Option<&str>,
        audit: &Audit,
    ) -> Result<Erased, StoreError> {
        self.write(Lock::Rows, async |c| {
            let ids: Vec<String> = c
                .query("SELECT id FROM calibrations WHERE \"user\" = $1 AND ($2 IS NULL OR owner = $2) ORDER BY created_at, id")
                .bind(user)
                .bind(owner)
                .fetch_all()
                .await?
                .iter()
                .map(|r| r.get("id"))
                .collect::<Result<_, _>>()?;
            let mut sessions = 0;
            for id in &ids {
                // The calibration first: on PostgreSQL this waits for a session record
                // being written for it (`record_session` share-locks the calibration),
                // and the records' delete, a statement after, then sees that record.
                c.query("DELETE FROM calibrations WHERE id = $1")
                    .bind(id.as_str())
                    .execute()
                    .await?;
                sessions += c
                    .query("DELETE FROM sessions WHERE calibration_id = $1")
                    .bind(id.as_str())
                    .execute()
                    .await?;
                c.query("DELETE FROM idempotency WHERE object = $1")
                    .bind(id.as_str())
                    .execute()
                    .await?;
            }
            // For every server's poll: the streams of these close there too.
            if !ids.is_empty() {
                let seq = super::principals::bump(c).await?;
                let at = now_rfc3339();
                for id in &ids {
                    c.query("INSERT INTO erasures (calibration_id, seq, erased_at) VALUES ($1, $2, $3) ON CONFLICT (calibration_id) DO NOTHING")
                        .bind(id.as_str())
                        .bind(seq)
                        .bind(at.as_str())
                        .execute()
                        .await?;
                }
            }
            let erased = Erased {
                user: user.to_string(),
                calibrations: ids,
                sessions,
            };
            audit
                .clone()
                .with_detail(serde_json::json!({
                    "calibrations": erased.calibrations,
                    "sessions": erased.sessions,
                }))
                .write_in(c, None)
                .await?;
            Ok(erased)
        })
        .await
    }

    /// True when a calibration with this id is stored (one read of the primary key's
    /// index), so a server can check a calibration it keeps prepared is still there.
    pub async fn calibration_exists(&self, id: &str) -> Result<bool, StoreError> {
        Ok(self.calibration_access(id).await?.is_some())
    }

    /// The stored calibration's revision and owner, `None` when there is none with
    /// this id (one read by the primary key), so a server can check a model it keeps
    /// prepared is still there, still current, and the caller's to use.
    pub async fn calibration_access(
        &self,
        id: &str,
    ) -> Result<Option<(i64, Option<String>)>, StoreError> {
        let row = self
            .read(async |c| {
                Ok(
                    c.query("SELECT revision, owner FROM calibrations WHERE id = $1")
                        .bind(id)
                        .fetch_optional()
                        .await?,
                )
            })
            .await?;
        row.map(|r| Ok((r.get("revision")?, r.get("owner")?)))
            .transpose()
    }

    /// Replaces a calibration's model (and mode, base persons, hand size) in one
    /// statement, bumping its revision, provided it is still at `from_revision`.
    /// `Ok(false)`: no calibration with this id at that revision (deleted, or changed
    /// by another writer since it was read); nothing was written.
    pub async fn update_calibration(
        &self,
        id: &str,
        update: CalibrationUpdate,
        audit: &Audit,
        answer: Option<&Sealed>,
    ) -> Result<bool, StoreError> {
        self.write(Lock::Rows, async |c| {
            let n = c
                .query(
                    "UPDATE calibrations SET mode = $1, hand_size_cm = $2, extrapolated = $3, base_persons = $4, model = $5, revision = revision + 1 WHERE id = $6 AND revision = $7",
                )
                .bind(to_json(&update.mode))
                .bind(update.model.hand_size_cm)
                .bind(update.model.extrapolated)
                .bind(to_json(&update.base_persons))
                .bind(to_json(&update.model))
                .bind(id)
                .bind(update.from_revision)
                .execute()
                .await?;
            if n == 1 {
                audit.write_in(c, None).await?;
                if let Some(answer) = answer {
                    answer.write_in(c).await?;
                }
            }
            Ok(n == 1)
        })
        .await
    }
}
