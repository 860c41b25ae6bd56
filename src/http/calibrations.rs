//! Calibrations (client endpoints): a user model generated from one fist, stored with
//! the calibration, and batch estimation with it.
use super::base_persons::hand_size_model;
use super::error::ApiError;
use super::extract::{Json, JsonResponse, Query};
use super::input::{check_name, check_normalized, check_raw};
use super::{Client, no_content};
use crate::app::AppState;
use crate::estimation::wire;
use crate::estimation::{
    BasePerson, EstimatorKind, Model, Normalization, Sensors, UserModel, fixed_model,
    personalized_model,
};
use crate::store::{CalibrationMode, CalibrationRow, NewCalibration, UsedBasePerson};
use axum::extract::{Path, State};
use axum::http::{StatusCode, header};
use axum::response::Response;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::time::Instant;

/// Most fist frames one calibration takes (at 75 Hz, over two minutes).
pub const MAX_FIST_FRAMES: usize = 10_000;
/// Most frames one estimate request takes.
pub const MAX_ESTIMATE_FRAMES: usize = 10_000;
/// Calibrations listed at most per request.
pub const MAX_LIST: usize = 1000;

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
    /// `"personalized"` (the default) or `{"fixed": "<base person id>"}`.
    #[serde(default = "personalized")]
    mode: CalibrationMode,
}

fn personalized() -> CalibrationMode {
    CalibrationMode::Personalized
}

fn normalization(body: NormalizationBody) -> Result<Normalization, ApiError> {
    match body {
        NormalizationBody::Coefficients(c) => {
            for (i, [n1, n2]) in c.iter().enumerate() {
                if !n1.is_finite() || !n2.is_finite() {
                    return Err(ApiError::invalid_input(format!(
                        "normalization coefficients of sensor {} are not finite",
                        i + 1
                    )));
                }
                // A zero gain maps every raw value to one point: nothing to estimate from.
                if n1.abs() < 1e-9 {
                    return Err(ApiError::invalid_input(format!(
                        "normalization gain N1 of sensor {} is zero",
                        i + 1
                    )));
                }
            }
            Ok(Normalization { coefficients: c })
        }
        NormalizationBody::Samples(s) => {
            let samples = [
                (0.0, s.at_0),
                (30.0, s.at_30),
                (60.0, s.at_60),
                (90.0, s.at_90),
            ];
            for (angle, raw) in &samples {
                check_raw(format_args!("normalization sample at {angle} degrees"), raw)?;
            }
            Normalization::fit(&samples).map_err(|e| {
                ApiError::invalid_input(format!("normalization samples cannot be fitted: {e}"))
            })
        }
    }
}

#[derive(Serialize)]
struct CalibrationOut<'a> {
    id: &'a str,
    user: &'a str,
    mode: &'a CalibrationMode,
    hand_size_cm: f64,
    base_persons: &'a [UsedBasePerson],
    extrapolated: bool,
    model: &'a UserModel,
    #[serde(skip_serializing_if = "Option::is_none")]
    normalization: Option<&'a Normalization>,
    created_at: &'a str,
}

fn out(row: &CalibrationRow) -> CalibrationOut<'_> {
    CalibrationOut {
        id: &row.id,
        user: &row.user,
        mode: &row.mode,
        hand_size_cm: row.hand_size_cm,
        base_persons: &row.base_persons,
        extrapolated: row.extrapolated,
        model: &row.model,
        normalization: row.normalization.as_ref(),
        created_at: &row.created_at,
    }
}

/// The 404 of every route that names a calibration, the stream included.
pub fn unknown_calibration(id: &str) -> ApiError {
    ApiError::not_found(format!("no calibration with id {id}"))
}

pub async fn create(
    State(state): State<AppState>,
    _: Client,
    Json(body): Json<CalibrationBody>,
) -> Result<JsonResponse, ApiError> {
    check_name("user", &body.user)?;
    if body.fist.is_empty() || body.fist.len() > MAX_FIST_FRAMES {
        return Err(ApiError::invalid_input(format!(
            "fist has {} frames; it needs 1 to {MAX_FIST_FRAMES}",
            body.fist.len()
        )));
    }
    let normalization = body.normalization.map(normalization).transpose()?;
    let mut fist = Vec::with_capacity(body.fist.len());
    for (i, s) in body.fist.iter().enumerate() {
        let what = format_args!("fist frame {i}");
        let s = match &normalization {
            Some(n) => {
                check_raw(what, s)?;
                n.apply(s)
            }
            None => *s,
        };
        check_normalized(what, &s)?;
        fist.push(s);
    }

    let rows = state.store.all_base_persons().await?;
    let bases: Vec<BasePerson> = rows.iter().map(|r| r.profile.clone()).collect();
    let model = match &body.mode {
        CalibrationMode::Personalized => {
            if rows.len() < 2 {
                return Err(ApiError::insufficient_base_persons(
                    super::error::PERSONALIZED,
                    rows.len(),
                    2,
                ));
            }
            let hsm = hand_size_model(&rows)?;
            personalized_model(&bases, &hsm, &fist)?
        }
        CalibrationMode::Fixed(id) => {
            let index = rows.iter().position(|r| &r.id == id).ok_or_else(|| {
                ApiError::not_found(format!(
                    "mode.fixed names base person {id}, which does not exist"
                ))
            })?;
            let hsm = if rows.len() >= 2 {
                Some(hand_size_model(&rows)?)
            } else {
                None
            };
            fixed_model(&bases, index, hsm.as_ref(), &fist)?
        }
    };
    // The model must be usable before it is stored.
    Model::new(&model.motions)
        .map_err(|e| ApiError::conflict(format!("the generated model cannot be used: {e}")))?;
    let mut used = Vec::with_capacity(model.base_persons.len());
    for w in &model.base_persons {
        let row = rows.get(w.index).ok_or_else(|| {
            ApiError::internal(
                "calibration",
                &std::io::Error::other(format!("base person index {} out of range", w.index)),
            )
        })?;
        used.push(UsedBasePerson {
            id: row.id.clone(),
            hand_size_cm: w.hand_size_cm,
            weight: w.weight,
        });
    }
    JsonResponse::ok(&(&model, &used)).checked()?;
    let row = state
        .store
        .insert_calibration(NewCalibration {
            user: body.user,
            mode: body.mode,
            base_persons: used,
            model,
            normalization,
        })
        .await?;
    tracing::info!(id = %row.id, user = %row.user, hand_size_cm = row.hand_size_cm, "calibration stored");
    // Answer with what was stored, read back, so POST and GET agree to the last bit.
    let row = state
        .store
        .get_calibration(&row.id)
        .await?
        .ok_or_else(|| unknown_calibration(&row.id))?;
    Ok(JsonResponse::new(StatusCode::CREATED, &out(&row))
        .header(header::LOCATION, &format!("/v1/calibrations/{}", row.id)))
}

pub async fn get(
    State(state): State<AppState>,
    _: Client,
    Path(id): Path<String>,
) -> Result<JsonResponse, ApiError> {
    let row = state
        .store
        .get_calibration(&id)
        .await?
        .ok_or_else(|| unknown_calibration(&id))?;
    Ok(JsonResponse::ok(&out(&row)))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ListQuery {
    user: Option<String>,
    limit: Option<usize>,
}

pub async fn list(
    State(state): State<AppState>,
    _: Client,
    Query(q): Query<ListQuery>,
) -> Result<JsonResponse, ApiError> {
    let limit = q.limit.unwrap_or(100);
    if limit == 0 || limit > MAX_LIST {
        return Err(ApiError::invalid_input(format!(
            "limit is {limit}; it must be 1 to {MAX_LIST}"
        )));
    }
    let items = state
        .store
        .list_calibrations(q.user.as_deref(), limit)
        .await?;
    Ok(JsonResponse::ok(
        &serde_json::json!({ "calibrations": items }),
    ))
}

pub async fn delete(
    State(state): State<AppState>,
    _: Client,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    if state.store.delete_calibration(&id).await? {
        state.models.invalidate(&id);
        Ok(no_content())
    } else {
        Err(unknown_calibration(&id))
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimateBody {
    /// Raw or normalized, as the calibration says.
    #[serde(with = "wire::sensors_vec")]
    frames: Vec<Sensors>,
    #[serde(default)]
    estimator: EstimatorKind,
}

#[derive(Serialize)]
struct EstimateOut {
    angles: [[f64; 3]; 5],
    ratios: BTreeMap<String, f64>,
}

pub async fn estimate(
    State(state): State<AppState>,
    _: Client,
    Path(id): Path<String>,
    Json(body): Json<EstimateBody>,
) -> Result<JsonResponse, ApiError> {
    if body.frames.is_empty() || body.frames.len() > MAX_ESTIMATE_FRAMES {
        return Err(ApiError::invalid_input(format!(
            "frames has {} entries; it needs 1 to {MAX_ESTIMATE_FRAMES}",
            body.frames.len()
        )));
    }
    let cal = state
        .models
        .get(&state.store, &id)
        .await?
        .ok_or_else(|| unknown_calibration(&id))?;
    let mut estimates = Vec::with_capacity(body.frames.len());
    for (i, frame) in body.frames.iter().enumerate() {
        let s = cal
            .prepare(frame)
            .map_err(|e| e.context(&format!("frame {i}")))?;
        let started = Instant::now();
        let est = cal
            .model
            .estimate(&s, body.estimator)
            .map_err(|e| ApiError::from(e).context(&format!("frame {i}")))?;
        state.metrics.frame_estimated(started.elapsed());
        let names = cal.model.motion_names();
        estimates.push(EstimateOut {
            angles: wire::angles::to_rows(&est.angles),
            ratios: names
                .iter()
                .cloned()
                .zip(est.ratios.iter().copied())
                .collect(),
        });
    }
    Ok(JsonResponse::ok(
        &serde_json::json!({ "estimates": estimates }),
    ))
}
