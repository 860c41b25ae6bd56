//! Base persons: adding (from a recording, fitted here, or a fitted profile),
//! replacing, renaming, deleting; the hand-size model over them (eq 3.1); Box's M
//! between two of them; and the bundled ones a new database starts with.
//!
//! The set of base persons and its hand-size model are kept in memory, tagged with
//! the database's base-person version (bumped by every write, by any server on the
//! database), so a calibration reads neither every profile nor refits eq 3.1, and a
//! base person added through another replica is seen by the next calibration here.
use super::audit::action;
use super::auth::Caller;
use super::idempotency::{Keyed, Outcome};
use super::input::{Name, validate_profile, validate_recording};
use super::{Service, ServiceError};
use crate::estimation::{
    BasePerson, CovarianceTest, FitDiagnostics, HandSizeModel, HandSizePoint, Recording,
    covariance_test, fit_base_person,
};
use crate::store::{BasePersonRow, BasePersonSummary};
use std::sync::Arc;

/// What a client sends to add or replace a base person.
#[derive(Debug)]
pub enum BasePersonInput {
    /// Fitted here (eqs 2.11-2.12, section 6).
    Recording(Box<Recording>),
    /// Fitted elsewhere.
    Profile(Box<BasePerson>),
}

/// The thesis rejects equality of covariances only at 0.001 (METHOD.md section 7).
pub const DEFAULT_ALPHA: f64 = 0.001;

/// The base persons as of one version of the database, with their hand-size model.
pub struct BaseSet {
    pub version: i64,
    /// By hand size, then id.
    pub rows: Vec<BasePersonRow>,
    pub profiles: Vec<BasePerson>,
    /// `None` with fewer than two base persons; `Err` when their fists make no line.
    pub hand_size: Option<Result<HandSizeModel, String>>,
}

impl BaseSet {
    fn new(version: i64, rows: Vec<BasePersonRow>) -> BaseSet {
        let profiles: Vec<BasePerson> = rows.iter().map(|r| r.profile.clone()).collect();
        let hand_size = (profiles.len() >= 2).then(|| {
            HandSizeModel::fit(
                profiles
                    .iter()
                    .map(|p| HandSizePoint {
                        fist_total: p.fist_total,
                        hand_size_cm: p.hand_size_cm,
                    })
                    .collect(),
            )
            .map_err(|e| e.to_string())
        });
        BaseSet {
            version,
            rows,
            profiles,
            hand_size,
        }
    }

    /// The hand-size regression (eq 3.1); fewer than two base persons cannot make one.
    /// `what` says what needs it, for the error.
    pub fn hand_size_model(&self, what: &'static str) -> Result<&HandSizeModel, ServiceError> {
        match &self.hand_size {
            None => Err(ServiceError::InsufficientBasePersons {
                what,
                got: self.rows.len(),
                need: 2,
            }),
            Some(Err(e)) => Err(ServiceError::Conflict(format!(
                "the base persons' fists do not give a hand-size model: {e}"
            ))),
            Some(Ok(m)) => Ok(m),
        }
    }
}

/// The hand-size model as `GET /v1/hand-size-model` shows it.
pub const HAND_SIZE_MODEL: &str =
    "the hand-size model (eq 3.1: a line through the base persons' fist totals)";

fn unknown(id: &str) -> ServiceError {
    ServiceError::NotFound {
        what: "base person",
        id: id.to_string(),
    }
}

impl Service {
    /// The current base persons, read again only when the database says they changed.
    pub async fn base_set(&self) -> Result<Arc<BaseSet>, ServiceError> {
        let version = self.store.base_persons_version().await?;
        if let Some(set) = self
            .bases
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .as_ref()
            && set.version == version
        {
            return Ok(set.clone());
        }
        let rows = self.store.all_base_persons().await?;
        let set = Arc::new(BaseSet::new(version, rows));
        *self.bases.lock().unwrap_or_else(|p| p.into_inner()) = Some(set.clone());
        Ok(set)
    }

    /// Validates (and for a recording, fits, off the async threads) what is stored.
    async fn prepare_base_person(
        input: BasePersonInput,
    ) -> Result<(BasePerson, Option<FitDiagnostics>), ServiceError> {
        match input {
            BasePersonInput::Profile(p) => {
                validate_profile(&p)?;
                Ok((*p, None))
            }
            BasePersonInput::Recording(rec) => {
                validate_recording(&rec)?;
                // Fitting is CPU work of tens of milliseconds.
                let (profile, diagnostics) =
                    tokio::task::spawn_blocking(move || fit_base_person(&rec))
                        .await
                        .map_err(|e| ServiceError::internal("fitting a base person", e))??;
                Ok((profile, Some(diagnostics)))
            }
        }
    }

    pub async fn add_base_person(
        &self,
        caller: &Caller,
        input: BasePersonInput,
        keyed: Option<&Keyed<'_, BasePersonRow>>,
    ) -> Result<Outcome<BasePersonRow>, ServiceError> {
        let entry = &self.entry(caller, action::BASE_PERSON_CREATE, None);
        let result = self
            .write_once(keyed, |answering| async move {
                let (profile, diagnostics) = Self::prepare_base_person(input).await?;
                let entry = entry
                    .clone()
                    .with_detail(serde_json::json!({"name": profile.name}));
                let row = self
                    .store
                    .insert_base_person(profile, diagnostics, &entry, answering)
                    .await?;
                tracing::info!(id = %row.id, name = %row.name, "base person stored");
                // What was stored, read back, so POST and GET agree to the last bit.
                self.base_person(&row.id).await
            })
            .await;
        self.refused(entry, result).await
    }

    pub async fn replace_base_person(
        &self,
        caller: &Caller,
        id: &str,
        input: BasePersonInput,
        keyed: Option<&Keyed<'_, BasePersonRow>>,
    ) -> Result<Outcome<BasePersonRow>, ServiceError> {
        let entry = &self.entry(caller, action::BASE_PERSON_REPLACE, Some(id));
        let result = self
            .write_once(keyed, |answering| async move {
                // Refuse an unknown id before doing the work of fitting.
                self.base_person(id).await?;
                let (profile, diagnostics) = Self::prepare_base_person(input).await?;
                self.store
                    .replace_base_person(id, profile, diagnostics, entry, answering)
                    .await?
                    .ok_or_else(|| unknown(id))?;
                self.base_person(id).await
            })
            .await;
        self.refused(entry, result).await
    }

    /// A new name; the profile and fit diagnostics stay as they are.
    pub async fn rename_base_person(
        &self,
        caller: &Caller,
        id: &str,
        name: &str,
    ) -> Result<BasePersonRow, ServiceError> {
        let entry = self
            .entry(caller, action::BASE_PERSON_RENAME, Some(id))
            .with_detail(serde_json::json!({"name": name}));
        let result = async {
            let name = Name::parse("name", name)?;
            self.store
                .rename_base_person(id, name.as_str(), &entry)
                .await?
                .ok_or_else(|| unknown(id))?;
            self.base_person(id).await
        }
        .await;
        self.refused(&entry, result).await
    }

    pub async fn delete_base_person(&self, caller: &Caller, id: &str) -> Result<(), ServiceError> {
        let entry = self.entry(caller, action::BASE_PERSON_DELETE, Some(id));
        let result = async {
            if self.store.delete_base_person(id, &entry).await? {
                Ok(())
            } else {
                Err(unknown(id))
            }
        }
        .await;
        self.refused(&entry, result).await
    }

    pub async fn base_person(&self, id: &str) -> Result<BasePersonRow, ServiceError> {
        self.store
            .get_base_person(id)
            .await?
            .ok_or_else(|| unknown(id))
    }

    pub async fn list_base_persons(&self) -> Result<Vec<BasePersonSummary>, ServiceError> {
        Ok(self.store.list_base_persons().await?)
    }

    /// Box's M per motion between two base persons (eqs 3.13-3.16).
    pub async fn covariance_test(
        &self,
        a: &str,
        b: &str,
        alpha: Option<f64>,
    ) -> Result<CovarianceTest, ServiceError> {
        let alpha = alpha.unwrap_or(DEFAULT_ALPHA);
        if !(alpha > 0.0 && alpha < 1.0) {
            return Err(ServiceError::invalid(format!(
                "alpha is {alpha}; it must lie strictly between 0 and 1"
            )));
        }
        let pa = self.base_person(a).await?;
        let pb = self.base_person(b).await?;
        tokio::task::spawn_blocking(move || covariance_test(&pa.profile, &pb.profile, alpha))
            .await
            .map_err(|e| ServiceError::internal("covariance test", e))?
            .map_err(ServiceError::from)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::ProblemCode;

    #[test]
    fn too_few_base_persons_for_the_hand_size_model_say_so() {
        let set = BaseSet::new(0, Vec::new());
        let p = set.hand_size_model(HAND_SIZE_MODEL).unwrap_err().problem();
        assert_eq!(p.code, ProblemCode::InsufficientBasePersons);
        assert!(p.detail.starts_with("the hand-size model"), "{}", p.detail);
        assert!(p.detail.ends_with("the server has 0"), "{}", p.detail);
    }
}
