//! Calibrations: a user model generated from one fist (and, for raw gloves, the
//! normalization poses), stored with the calibration so it outlives its base persons;
//! the prepared form sessions and batch estimates use; and admission of a stream.
use super::audit::action;
use super::auth::{Caller, Principal};
use super::base_persons::BaseSet;
use super::enrollment::{TrialInput, enroll_model, prepare_trials};
use super::idempotency::{Keyed, Outcome};
use super::input::{
    MAX_ESTIMATE_FRAMES, MAX_FIST_FRAMES, Name, RAW_BAND, check_sensors, normalize_frame,
};
use super::output::{Output, Shaped, Shaper};
use super::sessions::{Refused, Slot};
use super::{Service, ServiceError};
use crate::estimation::blend::{BlendInput, blend_model};
use crate::estimation::hand_joints::{Handedness, Splay};
use crate::estimation::hand_size::{
    HandSizeSource, ResolvedHandSize, adaptive_fist_estimate, check_measured_hand_size,
    fist_estimate, resolve_hand_size,
};
use crate::estimation::{
    AdaptiveInput, Estimate, EstimatorConfig, EstimatorKind, EstimatorState, Model, Normalization,
    ObjectDims, Sensors, Smoothing, UserModel, adaptive_model, fixed_model, interpolate_model,
};
use crate::store::{
    Answering, Audit, CalibrationMode, CalibrationRow, CalibrationSummary, Erased, NewCalibration,
    UsedBasePerson,
};
use std::sync::Arc;

/// MCP angles of the normalization poses (eq 2.6), in the order samples are given.
pub const NORMALIZATION_ANGLES: [f64; 4] = [0.0, 30.0, 60.0, 90.0];

/// How a raw glove is normalized (eq 2.6): coefficients computed elsewhere, or the raw
/// values of each finger with its MCP at 0, 30, 60 and 90 degrees, fitted here.
#[derive(Debug, Clone)]
pub enum NormalizationInput {
    Coefficients([[f64; 2]; 5]),
    Samples([Sensors; 4]),
}

/// A fitted normalization, with the raw samples it was fitted from when the client
/// sent samples (the adaptive mode reads the user's open hand from them, eq 10.4).
struct Fitted {
    normalization: Normalization,
    samples: Option<Vec<(f64, Sensors)>>,
}

impl NormalizationInput {
    fn fit(self) -> Result<Fitted, ServiceError> {
        match self {
            NormalizationInput::Coefficients(c) => {
                for (i, [n1, n2]) in c.iter().enumerate() {
                    if !n1.is_finite() || !n2.is_finite() {
                        return Err(ServiceError::invalid(format!(
                            "normalization coefficients of sensor {} are not finite",
                            i + 1
                        )));
                    }
                    // A zero gain maps every raw value to one point: nothing to estimate from.
                    if n1.abs() < 1e-9 {
                        return Err(ServiceError::invalid(format!(
                            "normalization gain N1 of sensor {} is zero",
                            i + 1
                        )));
                    }
                }
                Ok(Fitted {
                    normalization: Normalization { coefficients: c },
                    samples: None,
                })
            }
            NormalizationInput::Samples(samples) => {
                let pairs: Vec<(f64, Sensors)> =
                    NORMALIZATION_ANGLES.into_iter().zip(samples).collect();
                for (angle, raw) in &pairs {
                    check_sensors(
                        format_args!("normalization sample at {angle} degrees (raw)"),
                        raw,
                        RAW_BAND,
                    )?;
                }
                let normalization = Normalization::fit(&pairs).map_err(|e| {
                    ServiceError::invalid(format!("normalization samples cannot be fitted: {e}"))
                })?;
                Ok(Fitted {
                    normalization,
                    samples: Some(pairs),
                })
            }
        }
    }
}

/// A request for a calibration, as a client sends it.
#[derive(Debug, Clone)]
pub struct CalibrationInput {
    pub user: String,
    /// Clenched-fist frames: raw when `normalization` is given, else normalized.
    pub fist: Vec<Sensors>,
    pub normalization: Option<NormalizationInput>,
    pub mode: CalibrationMode,
    /// The user's measured hand length (wrist crease to the tip of the middle finger),
    /// cm: used in place of the fist's estimate.
    pub hand_size_cm: Option<f64>,
    /// The user's own trials, for mode `enrolled` (and only for it): enrolled into the
    /// blend model before it is stored. Frames raw or normalized like the fist.
    pub enrollment: Option<Vec<TrialInput>>,
    /// The client the calibration is made for (its id, as `GET /v1/clients` lists
    /// it): the admin's only, so that a calibration made in the panel can be a
    /// headset's own. `None`: the caller's.
    pub owner: Option<String>,
}

/// A calibration ready to estimate with: its model prepared (covariances factorized)
/// once, shared by every session and request that uses it.
pub struct PreparedCalibration {
    pub id: String,
    pub user: String,
    pub model: Model,
    /// `Some`: the client sends raw frames and they are normalized with this.
    pub normalization: Option<Normalization>,
    /// The hand size the model was made for, cm: the joints' bone lengths (eq 11.1).
    pub hand_size_cm: f64,
    /// The stored calibration's revision this was prepared from.
    pub revision: i64,
    /// How answers are shaped until a client asks otherwise: the angles only, a right
    /// hand (made once: the skeleton's bone lengths are the calibration's).
    pub shaper: Shaper,
}

impl PreparedCalibration {
    fn new(row: CalibrationRow) -> Result<PreparedCalibration, ServiceError> {
        let model = Model::from_user_model(&row.model).map_err(|source| {
            ServiceError::Store(crate::store::StoreError::Model {
                id: row.id.clone(),
                source,
            })
        })?;
        let hand_size_cm = row.model.hand_size_cm;
        Ok(PreparedCalibration {
            shaper: Shaper::new(hand_size_cm, Output::default(), Handedness::default())?,
            hand_size_cm,
            revision: row.revision,
            id: row.id,
            user: row.user,
            model,
            normalization: row.normalization,
        })
    }

    /// A calibration of `model` made outside the store, for the session machine's tests.
    #[cfg(test)]
    pub(crate) fn for_tests(
        model: Model,
        normalization: Option<Normalization>,
        hand_size_cm: f64,
    ) -> PreparedCalibration {
        PreparedCalibration {
            id: "cal".into(),
            user: "u".into(),
            model,
            normalization,
            hand_size_cm,
            revision: 0,
            shaper: Shaper::new(hand_size_cm, Output::default(), Handedness::default())
                .expect("a hand size within the band"),
        }
    }

    /// One client frame made ready to estimate (see [`normalize_frame`]).
    pub fn prepare(&self, s: &Sensors) -> Result<Sensors, ServiceError> {
        normalize_frame("frame", self.normalization.as_ref(), s)
    }
}

/// What a client asks of the estimator, each part optional: the estimator (by default
/// the calibration's own: the model's default estimator, `blend` for a blend or
/// enrolled calibration, `adaptive` for an adaptive one, else `likelihood`),
/// the object for `object_shape`, and smoothing.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EstimatorChoice {
    pub estimator: Option<EstimatorKind>,
    pub object: Option<ObjectDims>,
    pub smoothing: Option<Smoothing>,
}

impl EstimatorChoice {
    /// A stream's estimator state for `model`, or why the model cannot run it.
    pub fn state(&self, model: &Model) -> Result<EstimatorState, ServiceError> {
        if *self == EstimatorChoice::default() {
            return Ok(EstimatorState::for_model(model));
        }
        let config = EstimatorConfig {
            estimator: self.estimator.unwrap_or(model.default_estimator()),
            object: self.object,
            smoothing: self.smoothing,
        };
        Ok(EstimatorState::new(model, &config)?)
    }
}

/// Prepared calibrations kept at most; the least recently used goes first past this.
pub const MODEL_CACHE_CAPACITY: usize = 1024;

/// What a new calibration is generated from, for the error.
const PERSONALIZED: &str = "a personalized calibration";

fn unknown(id: &str) -> ServiceError {
    ServiceError::NotFound {
        what: "calibration",
        id: id.to_string(),
    }
}

/// The hand size a calibration is made for ([`resolve_hand_size`]). A measured size
/// outside the human range is the client's mistake, answered 422.
fn resolve(client_cm: Option<f64>, estimate: f64) -> Result<ResolvedHandSize, ServiceError> {
    if let Some(cm) = client_cm {
        check_measured_hand_size(cm).map_err(|e| ServiceError::Unprocessable(e.to_string()))?;
    }
    Ok(resolve_hand_size(client_cm, estimate)?)
}

/// The user model of `mode` from the current base persons, the user's normalized fist
/// and, when the client sent them, the normalization samples, made for the resolved
/// hand size: the client's measured one, else the fist's estimate held to the human
/// range (recorded in the model's `hand_size`). An estimate inside the range is used as
/// it is, so such a calibration is the one this server made before hand sizes were
/// resolved, to the bit.
fn generate(
    bases: &BaseSet,
    mode: &CalibrationMode,
    fist: &[Sensors],
    normalization: Option<&Fitted>,
    client_cm: Option<f64>,
) -> Result<UserModel, ServiceError> {
    match mode {
        // An enrolled calibration is a blend one with the trials enrolled after.
        CalibrationMode::Blend | CalibrationMode::Enrolled => {
            let hsm = bases.hand_size_model("a blend calibration")?;
            let resolved = resolve(client_cm, fist_estimate(hsm, fist)?)?;
            let samples =
                normalization.and_then(|f| f.samples.as_deref().map(|s| (&f.normalization, s)));
            let mut model = blend_model(&BlendInput::new(
                &bases.profiles,
                fist,
                samples,
                resolved.cm,
            ))?;
            model.hand_size = Some(resolved);
            Ok(model)
        }
        CalibrationMode::Adaptive => {
            if bases.profiles.len() < 2 {
                return Err(ServiceError::InsufficientBasePersons {
                    what: "an adaptive calibration",
                    got: bases.profiles.len(),
                    need: 2,
                });
            }
            let samples =
                normalization.and_then(|f| f.samples.as_deref().map(|s| (&f.normalization, s)));
            // eq 10.1's estimate, resolved, replaces the one the mode would make itself.
            let resolved = resolve(client_cm, adaptive_fist_estimate(&bases.profiles, fist)?)?;
            let mut model = adaptive_model(&AdaptiveInput {
                bases: &bases.profiles,
                fist,
                samples,
                hand_size_cm: Some(resolved.cm),
            })?;
            model.hand_size = Some(resolved);
            Ok(model)
        }
        CalibrationMode::Personalized => {
            let hsm = bases.hand_size_model(PERSONALIZED)?;
            let resolved = resolve(client_cm, fist_estimate(hsm, fist)?)?;
            let mut model = interpolate_model(&bases.profiles, resolved.cm)?;
            model.hand_size = Some(resolved);
            Ok(model)
        }
        CalibrationMode::Fixed(id) => {
            let index = bases.rows.iter().position(|r| &r.id == id).ok_or_else(|| {
                ServiceError::NotFound {
                    what: "base person (named by mode.fixed)",
                    id: id.clone(),
                }
            })?;
            // The base person's model unchanged; the hand size is only reported.
            let mut model = fixed_model(&bases.profiles, index, None, fist)?;
            let resolved = match bases.hand_size_model(PERSONALIZED).ok() {
                Some(hsm) => Some(resolve(client_cm, fist_estimate(hsm, fist)?)?),
                // No hand-size model (one base person): the measured size when given,
                // else the base person's own, as before.
                None => match client_cm {
                    Some(cm) => Some(ResolvedHandSize {
                        cm: check_measured_hand_size(cm)
                            .map_err(|e| ServiceError::Unprocessable(e.to_string()))?,
                        source: HandSizeSource::Client,
                        clamped: false,
                        fist_estimate_cm: None,
                    }),
                    None => None,
                },
            };
            if let Some(r) = resolved {
                model.hand_size_cm = r.cm;
                model.hand_size = Some(r);
            }
            Ok(model)
        }
    }
}

/// What `POST /v1/calibrations/{id}/estimate` asks for.
pub struct EstimateBatch<'a> {
    pub frames: &'a [Sensors],
    /// One per frame, when given.
    pub splay: Option<&'a [Splay]>,
    pub choice: &'a EstimatorChoice,
    pub output: &'a Output,
    pub hand: Handedness,
}

impl Service {
    /// Validates the request, generates the model of its mode and stores the result.
    /// With `keyed`, a retry of the same request gets the first one's answer.
    pub async fn create_calibration(
        &self,
        caller: &Caller,
        input: CalibrationInput,
        keyed: Option<&Keyed<'_, CalibrationRow>>,
    ) -> Result<Outcome<CalibrationRow>, ServiceError> {
        let entry = self.entry(caller, action::CALIBRATION_CREATE, None);
        let result = self
            .write_once(keyed, |answering| {
                self.create_calibration_as(caller, input, &entry, answering)
            })
            .await;
        self.refused(&entry, result).await
    }

    async fn create_calibration_as(
        &self,
        caller: &Caller,
        input: CalibrationInput,
        entry: &Audit,
        answering: Option<Answering<'_, CalibrationRow>>,
    ) -> Result<CalibrationRow, ServiceError> {
        let user = Name::parse("user", input.user)?;
        let owner = self.owner_for(caller, input.owner).await?;
        if input.fist.is_empty() || input.fist.len() > MAX_FIST_FRAMES {
            return Err(ServiceError::invalid(format!(
                "fist has {} frames; it needs 1 to {MAX_FIST_FRAMES}",
                input.fist.len()
            )));
        }
        let fitted = input
            .normalization
            .map(NormalizationInput::fit)
            .transpose()?;
        let normalization = fitted.as_ref().map(|f| f.normalization);
        let fist = input
            .fist
            .iter()
            .enumerate()
            .map(|(i, s)| {
                normalize_frame(format_args!("fist frame {i}"), normalization.as_ref(), s)
            })
            .collect::<Result<Vec<Sensors>, ServiceError>>()?;
        let trials = match (&input.mode, &input.enrollment) {
            (CalibrationMode::Enrolled, Some(trials)) => {
                Some(prepare_trials(trials, normalization.as_ref())?)
            }
            (CalibrationMode::Enrolled, None) => {
                return Err(ServiceError::invalid(
                    "mode enrolled needs an enrollment: {\"trials\": [{\"motion\", \"frames\"}, ...]}",
                ));
            }
            (_, Some(_)) => {
                return Err(ServiceError::invalid(
                    "an enrollment is taken with mode enrolled only; enroll an existing calibration with POST /v1/calibrations/{id}/enrollment",
                ));
            }
            (_, None) => None,
        };
        let bases = self.base_set().await?;
        let model = generate(
            &bases,
            &input.mode,
            &fist,
            fitted.as_ref(),
            input.hand_size_cm,
        )?;
        let model = match trials {
            Some(trials) => enroll_model(model, trials).await?.0,
            None => model,
        };
        // The model must be usable before it is stored.
        Model::from_user_model(&model).map_err(|e| {
            ServiceError::Conflict(format!("the generated model cannot be used: {e}"))
        })?;
        let used = model
            .base_persons
            .iter()
            .map(|w| {
                let row = bases.rows.get(w.index).ok_or_else(|| {
                    ServiceError::internal(
                        "calibration",
                        crate::estimation::EstimationError::Invalid {
                            detail: format!("base person index {} out of range", w.index),
                        },
                    )
                })?;
                Ok(UsedBasePerson {
                    id: row.id.clone(),
                    hand_size_cm: w.hand_size_cm,
                    weight: w.weight,
                })
            })
            .collect::<Result<Vec<_>, ServiceError>>()?;
        super::check_finite("the generated model", &(&model, &used))?;
        // The owner is named when it is not the caller (the admin's for a client).
        let entry = entry.clone().with_detail(match &owner {
            Some(owner) if caller.principal.id.as_ref() != Some(owner) => {
                serde_json::json!({"user": user.as_str(), "owner": owner})
            }
            _ => serde_json::json!({"user": user.as_str()}),
        });
        let row = self
            .store
            .insert_calibration(
                NewCalibration {
                    user: user.into_string(),
                    mode: input.mode,
                    base_persons: used,
                    model,
                    normalization,
                    owner,
                },
                &entry,
                answering,
            )
            .await?;
        tracing::info!(id = %row.id, user = %row.user, hand_size_cm = row.hand_size_cm, "calibration stored");
        // What was stored, read back, so POST and GET agree to the last bit.
        self.calibration(&caller.principal, &row.id).await
    }

    /// The owner to store for a calibration made by `caller`: the caller's own id,
    /// or the client named by `owner`, which only the admin may name (a client may
    /// name itself) and which must exist and not be deleted.
    async fn owner_for(
        &self,
        caller: &Caller,
        owner: Option<String>,
    ) -> Result<Option<String>, ServiceError> {
        let Some(owner) = owner else {
            return Ok(caller.principal.id.clone());
        };
        if caller.principal.id.as_deref() == Some(owner.as_str()) {
            return Ok(Some(owner));
        }
        if !caller.principal.is_admin() {
            return Err(ServiceError::Forbidden(
                "only the admin makes a calibration for another client; leave `owner` out to make it your own".into(),
            ));
        }
        match self.client(&owner).await {
            Ok(client) => Ok(Some(client.id)),
            Err(ServiceError::NotFound { .. }) => Err(ServiceError::invalid(format!(
                "owner: no client with id {} (GET /v1/clients lists them)",
                crate::problem::echo(&owner)
            ))),
            Err(e) => Err(e),
        }
    }

    /// A calibration the principal may see: one it does not is answered as one that
    /// does not exist (404, not 403, which would confirm it does).
    pub async fn calibration(
        &self,
        principal: &Principal,
        id: &str,
    ) -> Result<CalibrationRow, ServiceError> {
        self.store
            .get_calibration(id)
            .await?
            .filter(|row| principal.may_see(row.owner.as_deref()))
            .ok_or_else(|| unknown(id))
    }

    /// Newest first: the principal's own, or every one for the admin.
    pub async fn list_calibrations(
        &self,
        principal: &Principal,
        user: Option<&str>,
        limit: Option<usize>,
    ) -> Result<Vec<CalibrationSummary>, ServiceError> {
        let limit = super::input::list_limit(limit)?;
        Ok(self
            .store
            .list_calibrations(user, principal.owner_filter(), limit)
            .await?)
    }

    pub async fn delete_calibration(&self, caller: &Caller, id: &str) -> Result<(), ServiceError> {
        let entry = self.entry(caller, action::CALIBRATION_DELETE, Some(id));
        let result = async {
            self.calibration_must_exist(&caller.principal, id).await?;
            if self.store.delete_calibration(id, &entry).await? {
                self.forget_prepared(id);
                Ok(())
            } else {
                Err(unknown(id))
            }
        }
        .await;
        self.refused(&entry, result).await
    }

    /// Refuses an id that names no calibration the principal may see (one indexed
    /// read).
    pub async fn calibration_must_exist(
        &self,
        principal: &Principal,
        id: &str,
    ) -> Result<(), ServiceError> {
        match self.store.calibration_access(id).await? {
            Some((_, owner)) if principal.may_see(owner.as_deref()) => Ok(()),
            _ => Err(unknown(id)),
        }
    }

    /// Erases a user's calibrations (the caller's only, for a client; every one for
    /// the admin) and their session records, in one transaction with its audit entry;
    /// the streams of those calibrations here are closed. Erasing a user with nothing
    /// stored erases nothing and says so.
    pub async fn erase_user(&self, caller: &Caller, user: &str) -> Result<Erased, ServiceError> {
        let entry = self.entry(caller, action::USER_ERASE, Some(user));
        let result = async {
            let user = Name::parse("user", user)?;
            let erased = self
                .store
                .erase_user(user.as_str(), caller.principal.owner_filter(), &entry)
                .await?;
            for id in &erased.calibrations {
                self.forget_prepared(id);
            }
            self.sessions.close_for_calibrations(&erased.calibrations);
            tracing::info!(
                calibrations = erased.calibrations.len(),
                sessions = erased.sessions,
                "user erased"
            );
            Ok(erased)
        }
        .await;
        self.refused(&entry, result).await
    }

    /// A stream ticket for a calibration the principal may see, issued to them.
    pub async fn issue_ticket(
        &self,
        principal: &Principal,
        id: &str,
    ) -> Result<super::tickets::Ticket, ServiceError> {
        self.calibration_must_exist(principal, id).await?;
        Ok(self.tickets.issue(id, principal))
    }

    /// The principal a stream ticket was issued to, once; refused when its stored
    /// token has been revoked since.
    pub async fn redeem_ticket(&self, id: &str, ticket: &str) -> Result<Principal, ServiceError> {
        let principal = self.tickets.redeem(id, ticket)?;
        if let Some(token) = &principal.token_id
            && !self.store.token_is_live(token).await?
        {
            return Err(ServiceError::Forbidden(
                "the stream ticket was issued for a token that has been revoked".into(),
            ));
        }
        Ok(principal)
    }

    /// Drops every prepared revision of a calibration kept here.
    pub(crate) fn forget_prepared(&self, id: &str) {
        self.models.retain(|(k, _), _| k != id);
    }

    /// The prepared calibration, prepared on first use and shared after; many callers
    /// asking at once wait for one load. It is checked to still exist and to be at the
    /// revision prepared (another server on the same database may have deleted it, or
    /// changed its model by an enrollment), which is one indexed read: a changed
    /// calibration is prepared anew, and what was prepared before stays with the
    /// streams that hold it.
    pub async fn prepared(
        &self,
        principal: &Principal,
        id: &str,
    ) -> Result<Arc<PreparedCalibration>, ServiceError> {
        let Some((revision, owner)) = self.store.calibration_access(id).await? else {
            self.forget_prepared(id);
            return Err(unknown(id));
        };
        if !principal.may_see(owner.as_deref()) {
            return Err(unknown(id));
        }
        self.models
            .get_or_insert_async(&(id.to_string(), revision), async {
                let row = self
                    .store
                    .get_calibration(id)
                    .await?
                    .ok_or_else(|| unknown(id))?;
                Ok::<_, ServiceError>(Arc::new(PreparedCalibration::new(row)?))
            })
            .await
    }

    /// A batch of frames estimated in order, as one stream: with `config`, or the
    /// calibration's own estimator when none is given (a stateful estimator carries its
    /// state through the batch, the frames taken one nominal period apart). Each
    /// estimate is shaped as a stream's answer would be ([`Shaper`]): its angles within
    /// their anatomical ranges, the joints of `hand` when `output` asks for them, posed
    /// with the frame's `splay` when given (one per frame).
    pub async fn estimate(
        &self,
        principal: &Principal,
        id: &str,
        batch: EstimateBatch<'_>,
    ) -> Result<
        (
            Arc<PreparedCalibration>,
            EstimatorState,
            Vec<(Estimate, Shaped)>,
        ),
        ServiceError,
    > {
        let EstimateBatch {
            frames,
            splay,
            choice,
            output,
            hand,
        } = batch;
        if frames.is_empty() || frames.len() > MAX_ESTIMATE_FRAMES {
            return Err(ServiceError::invalid(format!(
                "frames has {} entries; it needs 1 to {MAX_ESTIMATE_FRAMES}",
                frames.len()
            )));
        }
        if let Some(splay) = splay {
            if splay.len() != frames.len() {
                return Err(ServiceError::invalid(format!(
                    "splay has {} entries and frames {}: give one splay per frame, or none",
                    splay.len(),
                    frames.len()
                )));
            }
            for (i, s) in splay.iter().enumerate() {
                super::output::check_splay(format_args!("frame {i}"), s)?;
            }
        }
        let cal = self.prepared(principal, id).await?;
        let shaper = if output.is_default() && hand == Handedness::default() {
            cal.shaper.clone()
        } else {
            Shaper::new(cal.hand_size_cm, output.clone(), hand)?
        };
        let mut state = choice.state(&cal.model)?;
        let mut out = Vec::with_capacity(frames.len());
        for (i, frame) in frames.iter().enumerate() {
            let at = || format!("frame {i}");
            let s = cal.prepare(frame).map_err(|e| e.context(at()))?;
            let started = std::time::Instant::now();
            let mut ratios = vec![0.0; cal.model.motion_names().len()];
            let mut angles = state
                .estimate_into(&cal.model, &s, None, &mut ratios)
                .map_err(|e| ServiceError::from(e).context(at()))?;
            let shaped = shaper
                .shape(&mut angles, splay.map(|s| &s[i]))
                .map_err(|e| e.context(at()))?;
            self.metrics.frame_estimated(started.elapsed());
            out.push((Estimate { angles, ratios }, shaped));
        }
        Ok((cal, state, out))
    }

    /// Everything that can refuse a new stream, in order: its calibration must exist
    /// and fewer than `--max-sessions` may be live. Tokens and origins are the
    /// transport's checks, made before.
    pub async fn admit_stream(
        &self,
        id: &str,
        principal: &Principal,
    ) -> Result<(Arc<PreparedCalibration>, Slot), ServiceError> {
        let calibration = self.prepared(principal, id).await?;
        let slot = self.sessions.admit(id, principal).map_err(|r| match r {
            Refused::Full { max } => ServiceError::TooManySessions { max },
            Refused::ShuttingDown => {
                ServiceError::Unavailable("the server is shutting down".into())
            }
        })?;
        Ok((calibration, slot))
    }
}
