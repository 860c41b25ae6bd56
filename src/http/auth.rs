//! Bearer tokens as REST carries them: the `Authorization` header only (tokens in
//! URLs end up in logs and histories, so REST never reads `?token=`), and the caller's
//! address for the audit log. The rules of who may do what are the service's
//! ([`crate::service::auth`]).
use super::error::ApiError;
use crate::service::auth::{Caller, Presented};
use crate::state::AppState;
use axum::extract::{ConnectInfo, FromRequestParts};
use axum::http::{HeaderMap, header, request::Parts};
use std::net::SocketAddr;

/// The credential of the `Authorization` header.
pub fn bearer(headers: &HeaderMap) -> Presented<'_> {
    Presented::from_authorization(headers.get(header::AUTHORIZATION).map(|v| v.as_bytes()))
}

fn address(parts: &Parts) -> Option<std::net::IpAddr> {
    parts
        .extensions
        .get::<ConnectInfo<SocketAddr>>()
        .map(|c| c.0.ip())
}

/// Extractor: the request carries an admin principal's token.
pub struct Admin(pub Caller);

impl FromRequestParts<AppState> for Admin {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        let principal = state.service.access.admin(bearer(&parts.headers)).await?;
        Ok(Admin(Caller {
            principal,
            address: address(parts),
        }))
    }
}

/// Extractor: the request may use client endpoints, as this principal.
pub struct Client(pub Caller);

impl FromRequestParts<AppState> for Client {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        let principal = state.service.access.client(bearer(&parts.headers)).await?;
        Ok(Client(Caller {
            principal,
            address: address(parts),
        }))
    }
}
