//! Extractors whose every rejection is a problem+json `invalid_input` (or 413/415) that
//! says what is wrong, and the JSON response that refuses to send `null` for a number.
use super::error::ApiError;
use crate::problem::ProblemCode;
use crate::service::ServiceError;
use crate::service::idempotency::{Answer, KeyedRequest, Outcome, RetryKey};
use axum::body::Bytes;
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::{HeaderMap, StatusCode, header, request::Parts};
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// A JSON request body (`application/json`), unknown fields refused by the types.
pub struct Json<T>(pub T);

/// Checks `Content-Type` is JSON (`application/json` or `application/*+json`) in
/// UTF-8: JSON is UTF-8 (RFC 8259), so a body declared in another charset is refused
/// rather than decoded as UTF-8 regardless.
fn check_json_type(headers: &HeaderMap) -> Result<(), ApiError> {
    let unsupported = |detail: String| ApiError::new(ProblemCode::UnsupportedMediaType, detail);
    let expected = "the request body must be JSON with `Content-Type: application/json`";
    let ct = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .ok_or_else(|| unsupported(expected.into()))?;
    let mut parts = ct.split(';');
    let essence = parts.next().unwrap_or("").trim().to_ascii_lowercase();
    let json = essence == "application/json"
        || (essence.starts_with("application/") && essence.ends_with("+json"));
    if !json {
        return Err(unsupported(expected.into()));
    }
    for param in parts {
        let Some((name, value)) = param.split_once('=') else {
            continue;
        };
        if name.trim().eq_ignore_ascii_case("charset") {
            let value = value.trim().trim_matches('"');
            if !value.eq_ignore_ascii_case("utf-8") && !value.eq_ignore_ascii_case("utf8") {
                return Err(unsupported(format!(
                    "the request body must be UTF-8 JSON; charset {:?} is not supported",
                    crate::problem::echo(value)
                )));
            }
        }
    }
    Ok(())
}

/// Turns a serde_json error into a sentence for the client.
pub fn json_error_detail(e: &serde_json::Error) -> String {
    let msg = e.to_string();
    if msg.starts_with("number out of range") {
        return format!("a number is out of range (not a finite 64-bit number): {msg}");
    }
    match e.classify() {
        serde_json::error::Category::Syntax => format!("malformed JSON: {msg}"),
        serde_json::error::Category::Eof => format!("incomplete JSON: {msg}"),
        serde_json::error::Category::Data => format!("invalid request body: {msg}"),
        serde_json::error::Category::Io => format!("cannot read the request body: {msg}"),
    }
}

/// Parses a JSON body.
pub fn parse_json<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ApiError> {
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err(ApiError::invalid_input(
            "the request body is empty; expected a JSON object",
        ));
    }
    serde_json::from_slice(bytes).map_err(|e| ApiError::invalid_input(json_error_detail(&e)))
}

impl<T: DeserializeOwned, S: Send + Sync> FromRequest<S> for Json<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, ApiError> {
        if let Err(e) = check_json_type(req.headers()) {
            // Read the body before refusing it (within the body limit and deadlines), so
            // a client still sending it gets the 415 rather than a broken connection.
            let _ = Bytes::from_request(req, state).await;
            return Err(e);
        }
        let limit = req.extensions().get::<BodyLimit>().map(|l| l.0);
        let bytes = Bytes::from_request(req, state).await.map_err(|r| {
            if r.status() == StatusCode::PAYLOAD_TOO_LARGE {
                ApiError::payload_too_large(limit.unwrap_or(0))
            } else {
                ApiError::invalid_input(format!("cannot read the request body: {}", r.body_text()))
            }
        })?;
        parse_json(&bytes).map(Json)
    }
}

/// The header a client names a write by, so a retry of it is answered as the first.
pub const IDEMPOTENCY_KEY: &str = "idempotency-key";
/// Set on an answer that was stored by an earlier request with the same key.
pub const IDEMPOTENT_REPLAYED: &str = "idempotent-replayed";

/// A request's `Idempotency-Key`, when it has one; 400 when it is malformed.
pub(super) fn idempotency_key(parts: &Parts) -> Result<Option<RetryKey>, ApiError> {
    match parts.headers.get(IDEMPOTENCY_KEY) {
        Some(value) => Ok(Some(RetryKey::parse(value.as_bytes())?)),
        None => Ok(None),
    }
}

/// The `Idempotency-Key` of a request, with its method and path.
fn keyed_request(parts: &Parts, body: &[u8]) -> Result<Option<KeyedRequest>, ApiError> {
    let Some(key) = idempotency_key(parts)? else {
        return Ok(None);
    };
    use sha2::Digest;
    Ok(Some(KeyedRequest {
        key,
        operation: format!("{} {}", parts.method, parts.uri.path()),
        body_digest: sha2::Sha256::digest(body).into(),
    }))
}

/// A JSON body ([`Json`]) and the request's `Idempotency-Key`, when it has one.
pub struct KeyedJson<T> {
    pub body: T,
    pub keyed: Option<KeyedRequest>,
}

impl<T: DeserializeOwned, S: Send + Sync> FromRequest<S> for KeyedJson<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, ApiError> {
        let (parts, body) = req.into_parts();
        let bytes = {
            let req = Request::from_parts(parts.clone(), body);
            if let Err(e) = check_json_type(req.headers()) {
                let _ = Bytes::from_request(req, state).await;
                return Err(e);
            }
            let limit = req.extensions().get::<BodyLimit>().map(|l| l.0);
            Bytes::from_request(req, state).await.map_err(|r| {
                if r.status() == StatusCode::PAYLOAD_TOO_LARGE {
                    ApiError::payload_too_large(limit.unwrap_or(0))
                } else {
                    ApiError::invalid_input(format!(
                        "cannot read the request body: {}",
                        r.body_text()
                    ))
                }
            })?
        };
        let keyed = keyed_request(&parts, &bytes)?;
        Ok(KeyedJson {
            body: parse_json(&bytes)?,
            keyed,
        })
    }
}

/// The `Idempotency-Key` of a request without a body.
pub struct Key(pub Option<KeyedRequest>);

impl<S: Send + Sync> FromRequestParts<S> for Key {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, ApiError> {
        keyed_request(parts, b"").map(Key)
    }
}

/// The answer of a keyed write: what it wrote, rendered as `render` does, or the
/// answer stored by the first request with its key (marked `Idempotent-Replayed`).
pub fn answered<T>(outcome: Outcome<T>, render: impl Fn(&T) -> Answer) -> JsonResponse {
    let (answer, replayed) = match outcome {
        Outcome::Fresh(t) => (render(&t), false),
        Outcome::Replayed(a) => (a, true),
    };
    let mut res = JsonResponse::new(
        StatusCode::from_u16(answer.status).unwrap_or(StatusCode::OK),
        &answer.body,
    );
    if let Some(location) = &answer.location {
        res = res.header(header::LOCATION, location);
    }
    if replayed {
        res = res.header(header::HeaderName::from_static(IDEMPOTENT_REPLAYED), "true");
    }
    res
}

/// An answer of `status` with `body` (JSON), about `object` (a calibration's id).
pub fn answer<T: Serialize>(status: StatusCode, body: &T, location: Option<String>) -> Answer {
    Answer {
        status: status.as_u16(),
        location,
        // Serializing the response types cannot fail; a `null` in them is caught when
        // the answer is sent.
        body: serde_json::to_value(body).unwrap_or(serde_json::Value::Null),
        object: None,
    }
}

/// The configured body limit, put in each request's extensions so rejections can say it.
#[derive(Debug, Clone, Copy)]
pub struct BodyLimit(pub usize);

/// Query parameters; unknown ones refused by the types.
pub struct Query<T>(pub T);

impl<T: DeserializeOwned, S: Send + Sync> FromRequestParts<S> for Query<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, ApiError> {
        axum::extract::Query::<T>::from_request_parts(parts, state)
            .await
            .map(|q| Query(q.0))
            .map_err(|r| ApiError::invalid_input(r.body_text()))
    }
}

/// A JSON response. Serde writes NaN and infinities as `null`, so the value is checked
/// first: a `null` anywhere is a fault of ours (our response types never hold a `None`
/// that would serialize), answered as 500 rather than sent.
pub struct JsonResponse {
    status: StatusCode,
    headers: Vec<(header::HeaderName, header::HeaderValue)>,
    body: Result<Vec<u8>, ApiError>,
}

/// A response we could not send as it was.
#[derive(Debug, thiserror::Error)]
enum ResponseFault {
    #[error("cannot serialize the response")]
    Serialize(#[source] serde_json::Error),
    #[error("response field {0} would be null (a number that is not finite)")]
    Null(String),
}

impl JsonResponse {
    pub fn new<T: Serialize>(status: StatusCode, value: &T) -> JsonResponse {
        let fault = |e| ApiError::from(ServiceError::internal("answering", e));
        let body = serde_json::to_value(value)
            .map_err(|e| fault(ResponseFault::Serialize(e)))
            .and_then(
                |v| match crate::service::find_null(&v, &mut String::from("$")) {
                    Some(path) => Err(fault(ResponseFault::Null(path))),
                    None => Ok(serde_json::to_vec(&v).unwrap_or_default()),
                },
            );
        JsonResponse {
            status,
            headers: Vec::new(),
            body,
        }
    }

    pub fn ok<T: Serialize>(value: &T) -> JsonResponse {
        Self::new(StatusCode::OK, value)
    }

    pub fn status(mut self, status: StatusCode) -> JsonResponse {
        self.status = status;
        self
    }

    pub fn header(mut self, name: header::HeaderName, value: &str) -> JsonResponse {
        if let Ok(v) = header::HeaderValue::from_str(value) {
            self.headers.push((name, v));
        }
        self
    }
}

impl IntoResponse for JsonResponse {
    fn into_response(self) -> Response {
        match self.body {
            Ok(bytes) => {
                let mut res = (
                    self.status,
                    [(header::CONTENT_TYPE, "application/json")],
                    bytes,
                )
                    .into_response();
                for (k, v) in self.headers {
                    res.headers_mut().insert(k, v);
                }
                res
            }
            Err(e) => e.into_response(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with_type(ct: &str) -> HeaderMap {
        let mut h = HeaderMap::new();
        h.insert(header::CONTENT_TYPE, ct.parse().unwrap());
        h
    }

    #[test]
    fn json_in_utf8_only() {
        for ok in [
            "application/json",
            "Application/JSON; charset=utf-8",
            "application/json;charset=\"UTF-8\"",
            "application/problem+json",
        ] {
            assert!(check_json_type(&with_type(ok)).is_ok(), "{ok}");
        }
        for bad in [
            "text/plain",
            "application/json; charset=latin1",
            "application/xml",
        ] {
            let e = check_json_type(&with_type(bad)).unwrap_err();
            assert_eq!(e.code(), ProblemCode::UnsupportedMediaType, "{bad}");
        }
        assert!(check_json_type(&HeaderMap::new()).is_err());
    }
}
