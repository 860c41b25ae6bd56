//! Bearer tokens as REST carries them: the `Authorization` header only (tokens in
//! URLs end up in logs and histories, so REST never reads `?token=`). The rules of who
//! may do what are the service's ([`crate::service::auth`]).
use super::error::ApiError;
use crate::service::auth::Presented;
use crate::state::AppState;
use axum::extract::FromRequestParts;
use axum::http::{HeaderMap, header, request::Parts};

/// The credential of the `Authorization` header.
pub fn bearer(headers: &HeaderMap) -> Presented<'_> {
    Presented::from_authorization(headers.get(header::AUTHORIZATION).map(|v| v.as_bytes()))
}

/// Extractor: the request carries the admin token.
pub struct Admin;

impl FromRequestParts<AppState> for Admin {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        state.service.tokens.admin(bearer(&parts.headers))?;
        Ok(Admin)
    }
}

/// Extractor: the request may use client endpoints.
pub struct Client;

impl FromRequestParts<AppState> for Client {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        state.service.tokens.client(bearer(&parts.headers))?;
        Ok(Client)
    }
}
