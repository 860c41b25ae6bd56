//! Clients and their tokens, managed by the admin (`/v1/clients`), and the audit log
//! (`GET /v1/audit`). A token's text is in the answer that draws it and nowhere else.
use super::error::ApiError;
use super::extract::{JsonResponse, Key, KeyedJson, Query, answer, answered};
use super::{Admin, no_content};
use crate::service::clients::{ClientView, DrawnToken};
use crate::state::AppState;
use crate::store::{AuditQuery, ClientScope};
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::Response;
use serde::Deserialize;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NewClientBody {
    name: String,
    /// `client` (its own calibrations) by default, or `admin`.
    #[serde(default)]
    scope: Option<ClientScope>,
}

/// `POST /v1/clients`: a client with its first token (shown in this answer only).
pub async fn create(
    State(state): State<AppState>,
    Admin(caller): Admin,
    KeyedJson { body, keyed }: KeyedJson<NewClientBody>,
) -> Result<JsonResponse, ApiError> {
    let render = |(client, token): &(ClientView, DrawnToken)| {
        answer(
            StatusCode::CREATED,
            &serde_json::json!({ "client": client, "token": token }),
            Some(format!("/v1/clients/{}", client.id)),
        )
    };
    let keyed = state
        .service
        .keyed(&caller.principal, keyed.as_ref(), &render);
    let outcome = state
        .service
        .create_client(&caller, body.name, body.scope, keyed.as_ref())
        .await?;
    Ok(answered(outcome, render))
}

pub async fn list(State(state): State<AppState>, _: Admin) -> Result<JsonResponse, ApiError> {
    Ok(JsonResponse::ok(&serde_json::json!({
        "clients": state.service.list_clients().await?,
    })))
}

pub async fn get(
    State(state): State<AppState>,
    _: Admin,
    Path(id): Path<String>,
) -> Result<JsonResponse, ApiError> {
    Ok(JsonResponse::ok(&state.service.client(&id).await?))
}

pub async fn delete(
    State(state): State<AppState>,
    Admin(caller): Admin,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    state.service.delete_client(&caller, &id).await?;
    Ok(no_content())
}

/// `POST /v1/clients/{id}/tokens`: another token (rotation); the old ones keep
/// working until revoked.
pub async fn draw_token(
    State(state): State<AppState>,
    Admin(caller): Admin,
    Path(id): Path<String>,
    Key(keyed): Key,
) -> Result<JsonResponse, ApiError> {
    let render = |token: &DrawnToken| answer(StatusCode::CREATED, token, None);
    let keyed = state
        .service
        .keyed(&caller.principal, keyed.as_ref(), &render);
    let outcome = state
        .service
        .draw_client_token(&caller, &id, keyed.as_ref())
        .await?;
    Ok(answered(outcome, render))
}

/// `DELETE /v1/clients/{id}/tokens/{token_id}`: revokes the token.
pub async fn revoke_token(
    State(state): State<AppState>,
    Admin(caller): Admin,
    Path((id, token)): Path<(String, String)>,
) -> Result<Response, ApiError> {
    state
        .service
        .revoke_client_token(&caller, &id, &token)
        .await?;
    Ok(no_content())
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AuditParams {
    limit: Option<usize>,
    /// Entries older than this sequence number (the previous page's last).
    before: Option<i64>,
    principal: Option<String>,
    action: Option<String>,
    object: Option<String>,
}

/// `GET /v1/audit`: entries newest first.
pub async fn audit(
    State(state): State<AppState>,
    _: Admin,
    Query(q): Query<AuditParams>,
) -> Result<JsonResponse, ApiError> {
    let entries = state
        .service
        .audit_log(
            AuditQuery {
                before: q.before,
                principal: q.principal,
                action: q.action,
                object: q.object,
                limit: 0,
            },
            q.limit,
        )
        .await?;
    Ok(JsonResponse::ok(&serde_json::json!({ "entries": entries })))
}
