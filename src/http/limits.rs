//! The REST side of the rate limits (the rule is the service's,
//! [`crate::service::limits`]): the extractor that takes one model fit from the
//! caller's allowance after its credential is checked and before its body is read
//! ([`Fit`]). Estimate batches are counted by frame, so their handler takes them once
//! the body is parsed. Every route that can answer 429 is in [`rate_limited_routes`],
//! which the OpenAPI check reads.
use super::error::ApiError;
use super::extract::idempotency_key;
use super::{Admin, Client};
use crate::service::auth::Caller;
use crate::state::AppState;
use axum::extract::FromRequestParts;
use axum::http::{Method, request::Parts};

/// A credential's extractor, and the caller it found.
pub trait Credential {
    fn caller(&self) -> &Caller;
}

impl Credential for Admin {
    fn caller(&self) -> &Caller {
        &self.0
    }
}

impl Credential for Client {
    fn caller(&self) -> &Caller {
        &self.0
    }
}

/// Extractor: the credential `A` (`Admin`, `Client`), then one model fit taken from
/// its caller's allowance, or 429 before the body is read. A request whose credential
/// is refused is answered 401/403 and costs nothing, and so does the retry of a keyed
/// write whose answer is stored ([`crate::service::Service::charge_fit`]).
pub struct Fit<A>(pub A);

impl<A> FromRequestParts<AppState> for Fit<A>
where
    A: Credential + FromRequestParts<AppState, Rejection = ApiError> + Send,
{
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        let credential = A::from_request_parts(parts, state).await?;
        // A malformed key is the body extractor's to refuse (400); here it is no key.
        let key = idempotency_key(parts).unwrap_or(None);
        state
            .service
            .charge_fit(credential.caller(), key.as_ref())
            .await?;
        Ok(Fit(credential))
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
