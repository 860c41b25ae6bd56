//! The REST side of the rate limits (the rule is the service's,
//! [`crate::service::limits`]): the key a request is counted under ([`ClientKey`]) and
//! the extractor that takes one model fit before the body is read ([`FitAllowed`]).
//! Estimate batches are counted by frame, so their handler takes them once the body is
//! parsed. Every route that can answer 429 is in [`rate_limited_routes`], which the
//! OpenAPI check reads.
use super::auth::bearer;
use super::error::ApiError;
use crate::service::limits::client_key;
use crate::state::AppState;
use axum::extract::{ConnectInfo, FromRequestParts};
use axum::http::{Method, request::Parts};
use std::net::SocketAddr;

/// Extractor: the key of the client's allowance (a digest of the token it presented
/// when the server accepts that token, else its address).
pub struct ClientKey(pub String);

impl FromRequestParts<AppState> for ClientKey {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        let peer = parts
            .extensions
            .get::<ConnectInfo<SocketAddr>>()
            .map(|c| c.0.ip());
        Ok(ClientKey(client_key(
            &state.service.tokens,
            bearer(&parts.headers),
            peer,
        )))
    }
}

/// Extractor: one model fit is taken from the client's allowance, or the request is
/// answered 429 before its body is read. It goes after the credential's extractor
/// (`Admin`, `Client`), so a request whose credential is refused costs nothing.
pub struct FitAllowed;

impl FromRequestParts<AppState> for FitAllowed {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        let ClientKey(key) = ClientKey::from_request_parts(parts, state).await?;
        state.service.limits.fit(&key)?;
        Ok(FitAllowed)
    }
}

/// The routes that can answer 429 `rate_limited`.
pub fn rate_limited_routes() -> Vec<(Method, &'static str)> {
    vec![
        (Method::POST, "/v1/base-persons"),
        (Method::PUT, "/v1/base-persons/{id}"),
        (Method::POST, "/v1/calibrations"),
        (Method::POST, "/v1/calibrations/{id}/enrollment"),
        (Method::POST, "/v1/calibrations/{id}/estimate"),
    ]
}
