//! Extractors whose every rejection is a problem+json `invalid_input` (or 413/415) that
//! says what is wrong, and the JSON response that refuses to send `null` for a number.
use super::error::ApiError;
use axum::body::Bytes;
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::{HeaderMap, StatusCode, header, request::Parts};
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// A JSON request body (`application/json`), unknown fields refused by the types.
pub struct Json<T>(pub T);

fn is_json(headers: &HeaderMap) -> bool {
    let Some(ct) = headers.get(header::CONTENT_TYPE) else {
        return false;
    };
    let Ok(ct) = ct.to_str() else { return false };
    let essence = ct
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    essence == "application/json"
        || (essence.starts_with("application/") && essence.ends_with("+json"))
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
        if !is_json(req.headers()) {
            return Err(ApiError::new(
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                "unsupported_media_type",
                "the request body must be JSON with `Content-Type: application/json`",
            ));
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

fn find_null(v: &serde_json::Value, path: &mut String) -> bool {
    match v {
        serde_json::Value::Null => true,
        serde_json::Value::Array(items) => items.iter().enumerate().any(|(i, x)| {
            let len = path.len();
            path.push_str(&format!("[{i}]"));
            let found = find_null(x, path);
            if !found {
                path.truncate(len);
            }
            found
        }),
        serde_json::Value::Object(map) => map.iter().any(|(k, x)| {
            let len = path.len();
            path.push('.');
            path.push_str(k);
            let found = find_null(x, path);
            if !found {
                path.truncate(len);
            }
            found
        }),
        _ => false,
    }
}

#[derive(Debug, thiserror::Error)]
#[error("response field {0} would be null (a number that is not finite)")]
struct NullInResponse(String);

impl JsonResponse {
    pub fn new<T: Serialize>(status: StatusCode, value: &T) -> JsonResponse {
        let body = serde_json::to_value(value)
            .map_err(|e| ApiError::internal("serializing a response", &e))
            .and_then(|v| {
                let mut path = String::from("$");
                if find_null(&v, &mut path) {
                    Err(ApiError::internal("response check", &NullInResponse(path)))
                } else {
                    Ok(serde_json::to_vec(&v).unwrap_or_default())
                }
            });
        JsonResponse {
            status,
            headers: Vec::new(),
            body,
        }
    }

    pub fn ok<T: Serialize>(value: &T) -> JsonResponse {
        Self::new(StatusCode::OK, value)
    }

    pub fn header(mut self, name: header::HeaderName, value: &str) -> JsonResponse {
        if let Ok(v) = header::HeaderValue::from_str(value) {
            self.headers.push((name, v));
        }
        self
    }

    /// Checks the body now, so a handler can refuse before it stores anything.
    pub fn checked(self) -> Result<JsonResponse, ApiError> {
        match self.body {
            Ok(_) => Ok(self),
            Err(e) => Err(e),
        }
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
