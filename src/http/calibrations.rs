//! Calibrations over REST (client endpoints): creating one from a fist, reading,
//! listing, deleting, batch estimation and stream tickets. Request and response shapes
//! only; the rules are the service's.
use super::error::ApiError;
use super::extract::{Json, JsonResponse, KeyedJson, Query, answer, answered};
use super::limits::Fit;
use super::{Client, no_content};
use crate::estimation::enrollment::EnrollmentSummary;
use crate::estimation::hand_joints::{Handedness, Splay};
use crate::estimation::hand_size::ResolvedHandSize;
use crate::estimation::{
    Estimate, EstimatorKind, Normalization, ObjectDims, Sensors, Smoothing, UserModel, wire,
};
use crate::service::calibrations::{
    CalibrationInput, EstimateBatch, EstimatorChoice, NormalizationInput,
};
use crate::service::enrollment::TrialInput;
use crate::service::idempotency::Answer;
use crate::service::limits::client_key;
use crate::service::output::{ClampedList, Output, Shaped};
use crate::state::AppState;
use crate::store::{CalibrationMode, CalibrationRow, UsedBasePerson};
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::Response;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Raw values of each finger with the MCP joint at 0, 30, 60 and 90 degrees (eq 2.6).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NormalizationSamples {
    #[serde(rename = "0", with = "wire::sensors")]
    at_0: Sensors,
    #[serde(rename = "30", with = "wire::sensors")]
    at_30: Sensors,
    #[serde(rename = "60", with = "wire::sensors")]
    at_60: Sensors,
    #[serde(rename = "90", with = "wire::sensors")]
    at_90: Sensors,
}

/// `{"coefficients": [[N1, N2] x 5]}` or `{"samples": {"0": [...], ...}}`.
#[derive(Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NormalizationBody {
    Coefficients([[f64; 2]; 5]),
    Samples(NormalizationSamples),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationBody {
    user: String,
    /// Clenched-fist frames: raw when `normalization` is given, else normalized.
    #[serde(with = "wire::sensors_vec")]
    fist: Vec<Sensors>,
    #[serde(default)]
    normalization: Option<NormalizationBody>,
    /// `"blend"` (the default), `"personalized"`, `"adaptive"`, `"enrolled"` (with
    /// `enrollment`) or `{"fixed": "<base person id>"}`.
    #[serde(default = "blend")]
    mode: CalibrationMode,
    /// The user's measured hand length, cm, used in place of the fist's estimate.
    #[serde(default)]
    hand_size_cm: Option<f64>,
    /// The user's own trials, for mode `"enrolled"`.
    #[serde(default)]
    enrollment: Option<EnrollmentBody>,
    /// The client it is made for (admin only); absent: the caller.
    #[serde(default)]
    owner: Option<String>,
}

fn blend() -> CalibrationMode {
    CalibrationMode::Blend
}

/// `{"trials": [{"motion": "...", "frames": [[5 numbers], ...]}, ...]}`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnrollmentBody {
    trials: Vec<TrialBody>,
}

/// One trial of a representative motion, open hand to completion; frames raw or
/// normalized as the calibration takes them.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialBody {
    motion: String,
    #[serde(with = "wire::sensors_vec")]
    frames: Vec<Sensors>,
}

impl EnrollmentBody {
    fn into_trials(self) -> Vec<TrialInput> {
        self.trials
            .into_iter()
            .map(|t| TrialInput {
                motion: t.motion,
                frames: t.frames,
            })
            .collect()
    }
}

impl From<CalibrationBody> for CalibrationInput {
    fn from(b: CalibrationBody) -> CalibrationInput {
        CalibrationInput {
            user: b.user,
            fist: b.fist,
            normalization: b.normalization.map(|n| match n {
                NormalizationBody::Coefficients(c) => NormalizationInput::Coefficients(c),
                NormalizationBody::Samples(s) => {
                    NormalizationInput::Samples([s.at_0, s.at_30, s.at_60, s.at_90])
                }
            }),
            mode: b.mode,
            hand_size_cm: b.hand_size_cm,
            enrollment: b.enrollment.map(EnrollmentBody::into_trials),
            owner: b.owner,
        }
    }
}

#[derive(Serialize)]
struct CalibrationOut<'a> {
    id: &'a str,
    user: &'a str,
    mode: &'a CalibrationMode,
    hand_size_cm: f64,
    /// How the hand size was reached; absent in calibrations made before it was kept.
    #[serde(skip_serializing_if = "Option::is_none")]
    hand_size: Option<&'a ResolvedHandSize>,
    base_persons: &'a [UsedBasePerson],
    extrapolated: bool,
    model: &'a UserModel,
    #[serde(skip_serializing_if = "Option::is_none")]
    normalization: Option<&'a Normalization>,
    created_at: &'a str,
    /// The principal that made it; absent for calibrations of the open mode.
    #[serde(skip_serializing_if = "Option::is_none")]
    owner: Option<&'a str>,
}

fn out(row: &CalibrationRow) -> JsonResponse {
    JsonResponse::ok(&fields(row))
}

fn fields(row: &CalibrationRow) -> CalibrationOut<'_> {
    CalibrationOut {
        id: &row.id,
        user: &row.user,
        mode: &row.mode,
        hand_size_cm: row.hand_size_cm,
        hand_size: row.model.hand_size.as_ref(),
        base_persons: &row.base_persons,
        extrapolated: row.extrapolated,
        model: &row.model,
        normalization: row.normalization.as_ref(),
        created_at: &row.created_at,
        owner: row.owner.as_deref(),
    }
}

pub async fn create(
    State(state): State<AppState>,
    Fit(Client(caller)): Fit<Client>,
    KeyedJson { body, keyed }: KeyedJson<CalibrationBody>,
) -> Result<JsonResponse, ApiError> {
    let render = |row: &CalibrationRow| Answer {
        object: Some(row.id.clone()),
        ..answer(
            StatusCode::CREATED,
            &fields(row),
            Some(format!("/v1/calibrations/{}", row.id)),
        )
    };
    let keyed = state
        .service
        .keyed(&caller.principal, keyed.as_ref(), &render);
    let outcome = state
        .service
        .create_calibration(&caller, body.into(), keyed.as_ref())
        .await?;
    Ok(answered(outcome, render))
}

/// `POST /v1/calibrations/{id}/enrollment`: the user's own trials added to the
/// calibration's model, in place; the calibration as GET now gives it, with the trials
/// per motion it holds.
pub async fn enroll(
    State(state): State<AppState>,
    Fit(Client(caller)): Fit<Client>,
    Path(id): Path<String>,
    KeyedJson { body, keyed }: KeyedJson<EnrollmentBody>,
) -> Result<JsonResponse, ApiError> {
    #[derive(Serialize)]
    struct Enrolled<'a> {
        #[serde(flatten)]
        calibration: CalibrationOut<'a>,
        enrollment: serde_json::Value,
    }
    let render = |(row, summary): &(CalibrationRow, EnrollmentSummary)| Answer {
        object: Some(row.id.clone()),
        ..answer(
            StatusCode::OK,
            &Enrolled {
                calibration: fields(row),
                enrollment: serde_json::json!({ "trials": summary.trials }),
            },
            None,
        )
    };
    let keyed = state
        .service
        .keyed(&caller.principal, keyed.as_ref(), &render);
    let outcome = state
        .service
        .enroll_calibration(&caller, &id, body.into_trials(), keyed.as_ref())
        .await?;
    Ok(answered(outcome, render))
}

pub async fn get(
    State(state): State<AppState>,
    Client(caller): Client,
    Path(id): Path<String>,
) -> Result<JsonResponse, ApiError> {
    Ok(out(&state
        .service
        .calibration(&caller.principal, &id)
        .await?))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ListQuery {
    user: Option<String>,
    limit: Option<usize>,
}

pub async fn list(
    State(state): State<AppState>,
    Client(caller): Client,
    Query(q): Query<ListQuery>,
) -> Result<JsonResponse, ApiError> {
    let items = state
        .service
        .list_calibrations(&caller.principal, q.user.as_deref(), q.limit)
        .await?;
    Ok(JsonResponse::ok(
        &serde_json::json!({ "calibrations": items }),
    ))
}

pub async fn delete(
    State(state): State<AppState>,
    Client(caller): Client,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    state.service.delete_calibration(&caller, &id).await?;
    Ok(no_content())
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimateBody {
    /// Raw or normalized, as the calibration says.
    #[serde(with = "wire::sensors_vec")]
    frames: Vec<Sensors>,
    /// By default the calibration's own (`blend` for a blend or enrolled one, `adaptive`
    /// for an adaptive one, else
    /// `likelihood`).
    #[serde(default)]
    estimator: Option<EstimatorKind>,
    /// The object's dimensions, for `object_shape`.
    #[serde(default)]
    object: Option<ObjectDims>,
    /// One Euro smoothing over the batch's frames, in order.
    #[serde(default)]
    smoothing: Option<Smoothing>,
    /// What each estimate carries; the angles only by default.
    #[serde(default)]
    output: Output,
    /// The hand the joints are posed for; right by default.
    #[serde(default)]
    hand: Handedness,
    /// Abduction per finger and frame, degrees, one per frame.
    #[serde(default)]
    splay: Option<Vec<Splay>>,
}

/// One estimate as a stream would answer it, without `seq` and `t`.
struct EstimateOut<'a> {
    estimate: &'a Estimate,
    shaped: &'a Shaped,
    motion_names: &'a [String],
    output: &'a Output,
}

impl Serialize for EstimateOut<'_> {
    fn serialize<S: serde::Serializer>(&self, ser: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = ser.serialize_map(None)?;
        if self.output.angles() {
            m.serialize_entry("angles", &wire::angles::to_rows(&self.estimate.angles))?;
        }
        let ratios: BTreeMap<&str, f64> = self
            .motion_names
            .iter()
            .map(String::as_str)
            .zip(self.estimate.ratios.iter().copied())
            .collect();
        m.serialize_entry("ratios", &ratios)?;
        if let Some(joints) = &self.shaped.joints {
            for layout in self.output.layouts() {
                m.serialize_entry(layout.name(), &joints.in_layout(layout))?;
            }
        }
        if self.shaped.clamped.any() {
            m.serialize_entry("clamped", &ClampedList(self.shaped.clamped))?;
        }
        m.end()
    }
}

pub async fn estimate(
    State(state): State<AppState>,
    Client(caller): Client,
    Path(id): Path<String>,
    Json(body): Json<EstimateBody>,
) -> Result<JsonResponse, ApiError> {
    // Counted by frame: known only now that the body is parsed.
    state
        .service
        .limits
        .estimate(&client_key(&caller), body.frames.len())?;
    let choice = EstimatorChoice {
        estimator: body.estimator,
        object: body.object,
        smoothing: body.smoothing,
    };
    let (cal, used, estimates) = state
        .service
        .estimate(
            &caller.principal,
            &id,
            EstimateBatch {
                frames: &body.frames,
                splay: body.splay.as_deref(),
                choice: &choice,
                output: &body.output,
                hand: body.hand,
            },
        )
        .await?;
    // Estimators without ratios (the line methods) answer an empty map.
    let names: &[String] = if used.kind().has_ratios() {
        cal.model.motion_names()
    } else {
        &[]
    };
    let estimates: Vec<EstimateOut> = estimates
        .iter()
        .map(|(estimate, shaped)| EstimateOut {
            estimate,
            shaped,
            motion_names: names,
            output: &body.output,
        })
        .collect();
    Ok(JsonResponse::ok(&serde_json::json!({
        "estimator": used.kind().name(),
        "estimates": estimates,
    })))
}

/// `POST /v1/calibrations/{id}/stream-tickets`: a short-lived, single-use ticket that
/// opens this calibration's stream without a token in its URL (for browsers).
pub async fn stream_ticket(
    State(state): State<AppState>,
    Client(caller): Client,
    Path(id): Path<String>,
) -> Result<JsonResponse, ApiError> {
    let ticket = state.service.issue_ticket(&caller.principal, &id).await?;
    Ok(JsonResponse::ok(&ticket).status(StatusCode::CREATED))
}

/// `DELETE /v1/users/{user}`: every calibration of the user (the caller's only, for a
/// client) and their session records, erased in one transaction; says how much.
pub async fn erase_user(
    State(state): State<AppState>,
    Client(caller): Client,
    Path(user): Path<String>,
) -> Result<JsonResponse, ApiError> {
    Ok(JsonResponse::ok(
        &state.service.erase_user(&caller, &user).await?,
    ))
}
