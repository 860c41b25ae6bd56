//! Base persons over REST (admin writes, reads open to clients), the hand-size model
//! and Box's M between two of them: request and response shapes only; the rules are
//! the service's.
use super::error::ApiError;
use super::extract::{Json, JsonResponse, KeyedJson, Query, answer, answered};
use super::limits::Fit;
use super::{Admin, Client, no_content};
use crate::estimation::{BasePerson, CovarianceTest, FitDiagnostics, Recording};
use crate::service::base_persons::{BasePersonInput, HAND_SIZE_MODEL};
use crate::state::AppState;
use crate::store::BasePersonRow;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::Response;
use serde::{Deserialize, Serialize};

/// `{"recording": {...}}` (fitted here) or `{"profile": {...}}` (fitted elsewhere).
#[derive(Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BasePersonBody {
    Recording(Box<Recording>),
    Profile(Box<BasePerson>),
}

impl From<BasePersonBody> for BasePersonInput {
    fn from(b: BasePersonBody) -> BasePersonInput {
        match b {
            BasePersonBody::Recording(r) => BasePersonInput::Recording(r),
            BasePersonBody::Profile(p) => BasePersonInput::Profile(p),
        }
    }
}

/// `PATCH`: the fields that can change without refitting.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PatchBody {
    name: String,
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

fn fields(row: &BasePersonRow) -> BasePersonOut<'_> {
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

fn out(row: &BasePersonRow) -> JsonResponse {
    JsonResponse::ok(&fields(row))
}

pub async fn create(
    State(state): State<AppState>,
    Fit(Admin(caller)): Fit<Admin>,
    KeyedJson { body, keyed }: KeyedJson<BasePersonBody>,
) -> Result<JsonResponse, ApiError> {
    let render = |row: &BasePersonRow| {
        answer(
            StatusCode::CREATED,
            &fields(row),
            Some(format!("/v1/base-persons/{}", row.id)),
        )
    };
    let keyed = state
        .service
        .keyed(&caller.principal, keyed.as_ref(), &render);
    let outcome = state
        .service
        .add_base_person(&caller, body.into(), keyed.as_ref())
        .await?;
    Ok(answered(outcome, render))
}

pub async fn replace(
    State(state): State<AppState>,
    Fit(Admin(caller)): Fit<Admin>,
    Path(id): Path<String>,
    KeyedJson { body, keyed }: KeyedJson<BasePersonBody>,
) -> Result<JsonResponse, ApiError> {
    let render = |row: &BasePersonRow| answer(StatusCode::OK, &fields(row), None);
    let keyed = state
        .service
        .keyed(&caller.principal, keyed.as_ref(), &render);
    let outcome = state
        .service
        .replace_base_person(&caller, &id, body.into(), keyed.as_ref())
        .await?;
    Ok(answered(outcome, render))
}

pub async fn patch(
    State(state): State<AppState>,
    Admin(caller): Admin,
    Path(id): Path<String>,
    Json(body): Json<PatchBody>,
) -> Result<JsonResponse, ApiError> {
    Ok(out(&state
        .service
        .rename_base_person(&caller, &id, &body.name)
        .await?))
}

pub async fn delete(
    State(state): State<AppState>,
    Admin(caller): Admin,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    state.service.delete_base_person(&caller, &id).await?;
    Ok(no_content())
}

pub async fn list(State(state): State<AppState>, _: Client) -> Result<JsonResponse, ApiError> {
    let items = state.service.list_base_persons().await?;
    Ok(JsonResponse::ok(
        &serde_json::json!({ "base_persons": items }),
    ))
}

pub async fn get(
    State(state): State<AppState>,
    _: Client,
    Path(id): Path<String>,
) -> Result<JsonResponse, ApiError> {
    Ok(out(&state.service.base_person(&id).await?))
}

#[derive(Serialize)]
struct HandSizePointOut<'a> {
    id: &'a str,
    name: &'a str,
    fist_total: f64,
    hand_size_cm: f64,
}

pub async fn get_hand_size_model(
    State(state): State<AppState>,
    _: Client,
) -> Result<JsonResponse, ApiError> {
    let set = state.service.base_set().await?;
    let model = set.hand_size_model(HAND_SIZE_MODEL)?;
    let points: Vec<HandSizePointOut> = set
        .rows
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
    let test = state.service.covariance_test(&a, &b, q.alpha).await?;
    Ok(JsonResponse::ok(&CovarianceOut {
        a: &a,
        b: &b,
        test: &test,
    }))
}
