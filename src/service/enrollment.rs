//! Enrollment: a calibration's model adapted to the user's own trials of its
//! representative motions (the estimation layer's `enroll`), at creation (mode
//! `enrolled`) or later, in place. The trials' frames are checked and normalized here
//! like every other frame of the user; what the estimation layer refuses (a motion the
//! model lacks, too few frames, a trial that never closes the hand) and every frame out
//! of its band is answered 422 naming the trial's index and motion, and nothing is
//! written.
//!
//! An enrollment in place replaces the stored model in one statement that also bumps
//! the calibration's revision, provided the calibration is still at the revision it was
//! read at (else it is read again and the trials applied to what is stored now, so two
//! enrollments at once both count). Servers compare that revision before using a model
//! they keep prepared ([`Service::prepared`]), so every session or estimate that starts
//! after the update uses the new model, on every server on the database; streams open
//! before keep the model they started with.
use super::audit::action;
use super::auth::Caller;
use super::idempotency::{Keyed, Outcome};
use super::input::{MAX_ENROLL_TRIALS, MAX_ESTIMATE_FRAMES, normalize_frame};
use super::{Service, ServiceError};
use crate::estimation::enrollment::{EnrollmentSummary, EnrollmentTrial, enroll};
use crate::estimation::{EstimationError, Model, Normalization, Sensors, UserModel};
use crate::store::{Answering, CalibrationMode, CalibrationRow, CalibrationUpdate};

/// One trial as a client sends it: a motion of the model, from open hand to its
/// completion; frames raw or normalized as the calibration takes them.
#[derive(Debug, Clone)]
pub struct TrialInput {
    pub motion: String,
    pub frames: Vec<Sensors>,
}

/// How often an enrollment in place is tried again when another writer changed the
/// calibration between its read and its update.
const ATTEMPTS: usize = 4;

/// Trial `k` refused, naming it and its motion (422).
fn refused(k: usize, motion: &str, what: impl std::fmt::Display) -> ServiceError {
    ServiceError::Unprocessable(format!(
        "enrollment trial {k} (motion {}): {what}",
        crate::problem::echo(motion)
    ))
}

/// The request's trials, bounded, their frames checked and normalized.
pub fn prepare_trials(
    trials: &[TrialInput],
    normalization: Option<&Normalization>,
) -> Result<Vec<EnrollmentTrial>, ServiceError> {
    if trials.is_empty() || trials.len() > MAX_ENROLL_TRIALS {
        return Err(ServiceError::invalid(format!(
            "enrollment has {} trials; it needs 1 to {MAX_ENROLL_TRIALS}",
            trials.len()
        )));
    }
    trials
        .iter()
        .enumerate()
        .map(|(k, t)| {
            if t.frames.len() > MAX_ESTIMATE_FRAMES {
                return Err(ServiceError::invalid(format!(
                    "enrollment trial {k} has {} frames; at most {MAX_ESTIMATE_FRAMES}",
                    t.frames.len()
                )));
            }
            let frames = t
                .frames
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    normalize_frame(format_args!("frame {i}"), normalization, s)
                        .map_err(|e| refused(k, &t.motion, e))
                })
                .collect::<Result<Vec<Sensors>, ServiceError>>()?;
            Ok(EnrollmentTrial {
                motion: t.motion.clone(),
                frames,
            })
        })
        .collect()
}

/// `enroll` off the async threads (it fits the trials), its refusals answered 422,
/// the model checked usable, its hand size kept.
pub async fn enroll_model(
    model: UserModel,
    trials: Vec<EnrollmentTrial>,
) -> Result<(UserModel, EnrollmentSummary), ServiceError> {
    let (enrolled, summary) = tokio::task::spawn_blocking(move || {
        enroll(&model, &trials).map(|(mut m, s)| {
            m.hand_size = model.hand_size;
            (m, s)
        })
    })
    .await
    .map_err(|e| ServiceError::internal("enrolling trials", e))?
    .map_err(|e| match e {
        EstimationError::Enrollment {
            trial,
            motion,
            reason,
        } => refused(trial, &motion, reason),
        other => ServiceError::from(other),
    })?;
    Model::from_user_model(&enrolled)
        .map_err(|e| ServiceError::Conflict(format!("the enrolled model cannot be used: {e}")))?;
    super::check_finite("the enrolled model", &enrolled)?;
    Ok((enrolled, summary))
}

impl Service {
    /// Adds the trials to a stored calibration's model, in place (see the module's
    /// header): the calibration as stored after, and the trials per motion it now holds.
    /// With `keyed`, a retry of the same request gets the first one's answer (and the
    /// trials are not enrolled twice).
    pub async fn enroll_calibration(
        &self,
        caller: &Caller,
        id: &str,
        trials: Vec<TrialInput>,
        keyed: Option<&Keyed<'_, (CalibrationRow, EnrollmentSummary)>>,
    ) -> Result<Outcome<(CalibrationRow, EnrollmentSummary)>, ServiceError> {
        let entry = self.entry(caller, action::CALIBRATION_ENROLL, Some(id));
        let result = self
            .write_once(keyed, |answering| {
                self.enroll_as(caller, id, trials, &entry, answering)
            })
            .await;
        self.refused(&entry, result).await
    }

    async fn enroll_as(
        &self,
        caller: &Caller,
        id: &str,
        trials: Vec<TrialInput>,
        entry: &crate::store::Audit,
        answering: Option<Answering<'_, (CalibrationRow, EnrollmentSummary)>>,
    ) -> Result<(CalibrationRow, EnrollmentSummary), ServiceError> {
        for _ in 0..ATTEMPTS {
            let row = self.calibration(&caller.principal, id).await?;
            let prepared = prepare_trials(&trials, row.normalization.as_ref())?;
            let (model, summary) = enroll_model(row.model.clone(), prepared).await?;
            // The answer is the calibration as the update leaves it.
            let answer = answering.map(|render| {
                render(&(
                    CalibrationRow {
                        mode: CalibrationMode::Enrolled,
                        hand_size_cm: model.hand_size_cm,
                        extrapolated: model.extrapolated,
                        model: model.clone(),
                        revision: row.revision + 1,
                        ..row.clone()
                    },
                    summary.clone(),
                ))
            });
            let updated = self
                .store
                .update_calibration(
                    id,
                    CalibrationUpdate {
                        mode: CalibrationMode::Enrolled,
                        base_persons: row.base_persons,
                        model,
                        from_revision: row.revision,
                    },
                    entry,
                    answer.as_ref(),
                )
                .await?;
            if updated {
                // This server's older revisions go now; other servers see the revision.
                self.forget_prepared(id);
                tracing::info!(id, "calibration enrolled");
                return Ok((self.calibration(&caller.principal, id).await?, summary));
            }
        }
        Err(ServiceError::Conflict(format!(
            "calibration {} changed {ATTEMPTS} times while it was being enrolled; try again",
            crate::problem::echo(id)
        )))
    }
}
