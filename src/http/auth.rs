//! Bearer tokens: admin writes need the admin token; client endpoints need a client
//! token when any are configured (the admin token is accepted there too). Compared in
//! constant time, every configured token checked, so timing says nothing about which.
use super::error::ApiError;
use crate::app::AppState;
use axum::extract::FromRequestParts;
use axum::http::{HeaderMap, header, request::Parts};
use subtle::ConstantTimeEq;

/// The token of `Authorization: Bearer <token>`; a header in another form is refused.
fn bearer(headers: &HeaderMap) -> Result<Option<&str>, ApiError> {
    let Some(value) = headers.get(header::AUTHORIZATION) else {
        return Ok(None);
    };
    let value = value
        .to_str()
        .map_err(|_| ApiError::unauthorized("the Authorization header is not valid text"))?;
    let (scheme, token) = value.split_once(' ').ok_or_else(|| {
        ApiError::unauthorized("the Authorization header must be `Bearer <token>`")
    })?;
    if !scheme.eq_ignore_ascii_case("bearer") || token.trim().is_empty() {
        return Err(ApiError::unauthorized(
            "the Authorization header must be `Bearer <token>`",
        ));
    }
    Ok(Some(token.trim()))
}

/// True when `given` equals one of `tokens`; always looks at all of them.
fn matches_any<'a>(given: &str, tokens: impl IntoIterator<Item = &'a str>) -> bool {
    let mut found = subtle::Choice::from(0);
    for t in tokens {
        found |= given.as_bytes().ct_eq(t.as_bytes());
    }
    found.into()
}

/// Admin check: `Authorization: Bearer <admin token>`.
pub fn check_admin(state: &AppState, headers: &HeaderMap) -> Result<(), ApiError> {
    match bearer(headers)? {
        None => Err(ApiError::unauthorized(
            "this endpoint needs the admin token: `Authorization: Bearer <token>`",
        )),
        Some(t) if matches_any(t, [state.config.admin_token.as_str()]) => Ok(()),
        Some(_) => Err(ApiError::forbidden("the token is not the admin token")),
    }
}

/// Client check: open when no client tokens are configured; otherwise a client token
/// (or the admin token) from the `Authorization` header or, for browser WebSockets that
/// cannot set headers, from `?token=`.
pub fn check_client_token(
    state: &AppState,
    headers: &HeaderMap,
    query_token: Option<&str>,
) -> Result<(), ApiError> {
    if state.config.client_tokens.is_empty() {
        return Ok(());
    }
    let given = match bearer(headers)? {
        Some(t) => Some(t),
        None => query_token.filter(|t| !t.is_empty()),
    };
    let Some(given) = given else {
        return Err(ApiError::unauthorized(
            "this endpoint needs a client token: `Authorization: Bearer <token>`",
        ));
    };
    let tokens = state
        .config
        .client_tokens
        .iter()
        .map(String::as_str)
        .chain([state.config.admin_token.as_str()]);
    if matches_any(given, tokens) {
        Ok(())
    } else {
        Err(ApiError::forbidden("the token is not a valid client token"))
    }
}

/// Extractor: the request carries the admin token.
pub struct Admin;

impl FromRequestParts<AppState> for Admin {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        check_admin(state, &parts.headers).map(|()| Admin)
    }
}

/// Extractor: the request may use client endpoints (header token only: tokens in URLs
/// end up in logs and histories, so REST does not take `?token=`).
pub struct Client;

impl FromRequestParts<AppState> for Client {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        check_client_token(state, &parts.headers, None).map(|()| Client)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_only_equal_tokens() {
        assert!(matches_any("abc", ["x", "abc"]));
        assert!(!matches_any("abc", ["abcd", "ab", ""]));
        assert!(!matches_any("", ["abc"]));
    }

    #[test]
    fn bearer_forms() {
        let mut h = HeaderMap::new();
        assert_eq!(bearer(&h).unwrap(), None);
        h.insert(header::AUTHORIZATION, "Bearer tok".parse().unwrap());
        assert_eq!(bearer(&h).unwrap(), Some("tok"));
        h.insert(header::AUTHORIZATION, "Basic dXNlcg==".parse().unwrap());
        assert_eq!(bearer(&h).unwrap_err().code(), "unauthorized");
        h.insert(header::AUTHORIZATION, "Bearer ".parse().unwrap());
        assert_eq!(bearer(&h).unwrap_err().code(), "unauthorized");
    }
}
