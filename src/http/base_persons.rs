//! Base persons (admin writes, reads open to clients), the hand-size model over them
//! and Box's M covariance test between two of them.
use super::error::ApiError;
use super::extract::{Json, JsonResponse, Query};
use super::input::{validate_profile, validate_recording};
use super::{Admin, Client, no_content};
use crate::app::AppState;
use crate::estimation::{
    BasePerson, CovarianceTest, FitDiagnostics, HandSizeModel, HandSizePoint, Recording,
    covariance_test, fit_base_person,
};
use crate::store::BasePersonRow;
use axum::extract::{Path, State};
use axum::http::{StatusCode, header};
use axum::response::Response;
use serde::{Deserialize, Serialize};

/// `{"recording": {...}}` (fitted here) or `{"profile": {...}}` (fitted elsewhere).
#[derive(Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BasePersonBody {
    Recording(Box<Recording>),
    Profile(Box<BasePerson>),
}

#[derive(Serialize)]
struct BasePersonOut<'a> {
    id: &'a str,
    name: &'a str,
    hand_size_cm: f64,
    motions: &'a [String],
    created_at: &'a str,
    updated_at: &'a str,
    profile: &'a BasePerson,
    #[serde(skip_serializing_if = "Option::is_none")]
    diagnostics: Option<&'a FitDiagnostics>,
}

fn out(row: &BasePersonRow) -> BasePersonOut<'_> {
    BasePersonOut {
        id: &row.id,
        name: &row.name,
        hand_size_cm: row.hand_size_cm,
        motions: &row.motions,
        created_at: &row.created_at,
        updated_at: &row.updated_at,
        profile: &row.profile,
        diagnostics: row.diagnostics.as_ref(),
    }
}

/// Validates (and for a recording, fits) a body into what is stored. The answer is
/// checked for non-finite numbers before anything is stored.
async fn prepare(body: BasePersonBody) -> Result<(BasePerson, Option<FitDiagnostics>), ApiError> {
    let (profile, diagnostics) = match body {
        BasePersonBody::Profile(p) => {
            validate_profile(&p)?;
            (*p, None)
        }
        BasePersonBody::Recording(rec) => {
            validate_recording(&rec)?;
            // Fitting is CPU work of tens of milliseconds: off the async threads.
            let fitted = tokio::task::spawn_blocking(move || fit_base_person(&rec))
                .await
                .map_err(|e| ApiError::internal("fitting a base person", &e))??;
            (fitted.0, Some(fitted.1))
        }
    };
    JsonResponse::ok(&profile).checked()?;
    if let Some(d) = &diagnostics {
        JsonResponse::ok(d).checked()?;
    }
    Ok((profile, diagnostics))
}

fn unknown(id: &str) -> ApiError {
    ApiError::not_found(format!("no base person with id {id}"))
}

pub async fn create(
    State(state): State<AppState>,
    _: Admin,
    Json(body): Json<BasePersonBody>,
) -> Result<JsonResponse, ApiError> {
    let (profile, diagnostics) = prepare(body).await?;
    let row = state.store.insert_base_person(profile, diagnostics).await?;
    tracing::info!(id = %row.id, name = %row.name, "base person stored");
    // Answer with what was stored, read back: serde_json's float parsing may differ
    // from the fitted value in the last bit, and POST and GET must agree.
    let row = state
        .store
        .get_base_person(&row.id)
        .await?
        .ok_or_else(|| unknown(&row.id))?;
    Ok(JsonResponse::new(StatusCode::CREATED, &out(&row))
        .header(header::LOCATION, &format!("/v1/base-persons/{}", row.id)))
}

pub async fn replace(
    State(state): State<AppState>,
    _: Admin,
    Path(id): Path<String>,
    Json(body): Json<BasePersonBody>,
) -> Result<JsonResponse, ApiError> {
    if state.store.get_base_person(&id).await?.is_none() {
        return Err(unknown(&id));
    }
    let (profile, diagnostics) = prepare(body).await?;
    let row = state
        .store
        .replace_base_person(&id, profile, diagnostics)
        .await?
        .ok_or_else(|| unknown(&id))?;
    let row = state
        .store
        .get_base_person(&row.id)
        .await?
        .ok_or_else(|| unknown(&id))?;
    Ok(JsonResponse::ok(&out(&row)))
}

pub async fn delete(
    State(state): State<AppState>,
    _: Admin,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    if state.store.delete_base_person(&id).await? {
        Ok(no_content())
    } else {
        Err(unknown(&id))
    }
}

pub async fn list(State(state): State<AppState>, _: Client) -> Result<JsonResponse, ApiError> {
    let items = state.store.list_base_persons().await?;
    Ok(JsonResponse::ok(
        &serde_json::json!({ "base_persons": items }),
    ))
}

pub async fn get(
    State(state): State<AppState>,
    _: Client,
    Path(id): Path<String>,
) -> Result<JsonResponse, ApiError> {
    let row = state
        .store
        .get_base_person(&id)
        .await?
        .ok_or_else(|| unknown(&id))?;
    Ok(JsonResponse::ok(&out(&row)))
}

#[derive(Serialize)]
struct HandSizePointOut<'a> {
    id: &'a str,
    name: &'a str,
    fist_total: f64,
    hand_size_cm: f64,
}

/// The hand-size regression (eq 3.1) over the current base persons; fewer than two
/// cannot make one. Callers that need it for something else (a personalized
/// calibration) check the count first, so the detail names what they need it for.
pub fn hand_size_model(rows: &[BasePersonRow]) -> Result<HandSizeModel, ApiError> {
    if rows.len() < 2 {
        return Err(ApiError::insufficient_base_persons(
            "the hand-size model (eq 3.1: a line through the base persons' fist totals)",
            rows.len(),
            2,
        ));
    }
    let points = rows
        .iter()
        .map(|r| HandSizePoint {
            fist_total: r.profile.fist_total,
            hand_size_cm: r.profile.hand_size_cm,
        })
        .collect();
    HandSizeModel::fit(points).map_err(|e| {
        ApiError::conflict(format!(
            "the base persons' fists do not give a hand-size model: {e}"
        ))
    })
}

pub async fn get_hand_size_model(
    State(state): State<AppState>,
    _: Client,
) -> Result<JsonResponse, ApiError> {
    let rows = state.store.all_base_persons().await?;
    let model = hand_size_model(&rows)?;
    let points: Vec<HandSizePointOut> = rows
        .iter()
        .map(|r| HandSizePointOut {
            id: &r.id,
            name: &r.name,
            fist_total: r.profile.fist_total,
            hand_size_cm: r.profile.hand_size_cm,
        })
        .collect();
    Ok(JsonResponse::ok(&serde_json::json!({
        "a": model.a,
        "b": model.b,
        "r2": model.r2,
        "points": points,
    })))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CovarianceQuery {
    alpha: Option<f64>,
}

/// The thesis rejects equality only at 0.001 (METHOD.md section 7).
pub const DEFAULT_ALPHA: f64 = 0.001;

#[derive(Serialize)]
struct CovarianceOut<'a> {
    a: &'a str,
    b: &'a str,
    #[serde(flatten)]
    test: &'a CovarianceTest,
}

pub async fn get_covariance_test(
    State(state): State<AppState>,
    _: Client,
    Path((a, b)): Path<(String, String)>,
    Query(q): Query<CovarianceQuery>,
) -> Result<JsonResponse, ApiError> {
    let alpha = q.alpha.unwrap_or(DEFAULT_ALPHA);
    if !(alpha > 0.0 && alpha < 1.0) {
        return Err(ApiError::invalid_input(format!(
            "alpha is {alpha}; it must lie strictly between 0 and 1"
        )));
    }
    let pa = state
        .store
        .get_base_person(&a)
        .await?
        .ok_or_else(|| unknown(&a))?;
    let pb = state
        .store
        .get_base_person(&b)
        .await?
        .ok_or_else(|| unknown(&b))?;
    let test =
        tokio::task::spawn_blocking(move || covariance_test(&pa.profile, &pb.profile, alpha))
            .await
            .map_err(|e| ApiError::internal("covariance test", &e))??;
    Ok(JsonResponse::ok(&CovarianceOut {
        a: &a,
        b: &b,
        test: &test,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn too_few_base_persons_for_the_hand_size_model_say_so() {
        let e = hand_size_model(&[]).unwrap_err();
        assert_eq!(e.code(), "insufficient_base_persons");
        assert_eq!(e.status(), StatusCode::CONFLICT);
        assert!(
            e.detail().starts_with("the hand-size model"),
            "{}",
            e.detail()
        );
        assert!(!e.detail().contains("calibration"), "{}", e.detail());
        assert!(e.detail().ends_with("the server has 0"), "{}", e.detail());
    }
}
