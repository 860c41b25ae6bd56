//! Clients and their tokens, managed by the admin (`/v1/clients`), and the audit log
//! (`GET /v1/audit`). A token's text is in the answer that draws it and nowhere else.
use super::error::ApiError;
use super::extract::{Json, JsonResponse, Query};
use super::{Admin, no_content};
use crate::state::AppState;
use crate::store::{AuditQuery, ClientScope};
use axum::extract::{Path, State};
use axum::http::{StatusCode, header};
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
    Json(body): Json<NewClientBody>,
) -> Result<JsonResponse, ApiError> {
    let (client, token) = state
        .service
        .create_client(&caller, body.name, body.scope)
        .await?;
    Ok(JsonResponse::ok(&serde_json::json!({
        "client": client,
        "token": token,
    }))
    .status(StatusCode::CREATED)
    .header(header::LOCATION, &format!("/v1/clients/{}", client.id)))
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
) -> Result<JsonResponse, ApiError> {
    let token = state.service.draw_client_token(&caller, &id).await?;
    Ok(JsonResponse::ok(&token).status(StatusCode::CREATED))
}

/// `DELETE /v1/clients/{id}/tokens/{token}`: revokes the token.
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
