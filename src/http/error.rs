//! The one mapping of every error to `application/problem+json` (RFC 9457), with a
//! stable `code` clients can branch on. 5xx details go to the log, never to the client.
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

pub const PROBLEM_JSON: &str = "application/problem+json";

/// What the estimation layer's `InsufficientBasePersons` is about: it is raised only
/// while generating a personalized model.
pub const PERSONALIZED: &str = "a personalized calibration";

/// The code of an error response, left in its extensions so the metrics layer can count
/// errors by code without parsing bodies.
#[derive(Debug, Clone, Copy)]
pub struct ProblemCode(pub &'static str);

/// An error answered to a client.
#[derive(Debug, Clone)]
pub struct ApiError {
    status: StatusCode,
    code: &'static str,
    detail: String,
    /// `WWW-Authenticate` or `Retry-After`, when the status calls for one.
    header: Option<(header::HeaderName, HeaderValue)>,
}

#[derive(Serialize)]
struct Problem<'a> {
    #[serde(rename = "type")]
    type_: String,
    title: &'a str,
    status: u16,
    detail: &'a str,
    code: &'a str,
}

/// A short human title per code (RFC 9457 `title`: the same for every occurrence).
fn title(code: &str) -> &'static str {
    match code {
        "invalid_input" => "Invalid input",
        "not_found" => "Not found",
        "conflict" => "Conflict",
        "unauthorized" => "Unauthorized",
        "forbidden" => "Forbidden",
        "payload_too_large" => "Payload too large",
        "unsupported_media_type" => "Unsupported media type",
        "method_not_allowed" => "Method not allowed",
        "insufficient_base_persons" => "Not enough base persons",
        "too_many_sessions" => "Too many sessions",
        "unavailable" => "Service unavailable",
        "internal" => "Internal error",
        _ => "Error",
    }
}

impl ApiError {
    pub fn new(status: StatusCode, code: &'static str, detail: impl Into<String>) -> ApiError {
        ApiError {
            status,
            code,
            detail: detail.into(),
            header: None,
        }
    }

    pub fn status(&self) -> StatusCode {
        self.status
    }
    /// The stable code (`invalid_input`, `not_found`, ...).
    pub fn code(&self) -> &'static str {
        self.code
    }
    /// What is wrong, for the client (for 5xx, a generic sentence).
    pub fn detail(&self) -> &str {
        &self.detail
    }

    /// The same error with `what:` in front of its detail (e.g. which frame).
    pub fn context(mut self, what: &str) -> ApiError {
        self.detail = format!("{what}: {}", self.detail);
        self
    }

    pub fn invalid_input(detail: impl Into<String>) -> ApiError {
        Self::new(StatusCode::BAD_REQUEST, "invalid_input", detail)
    }
    pub fn not_found(detail: impl Into<String>) -> ApiError {
        Self::new(StatusCode::NOT_FOUND, "not_found", detail)
    }
    pub fn conflict(detail: impl Into<String>) -> ApiError {
        Self::new(StatusCode::CONFLICT, "conflict", detail)
    }
    /// No credentials, or credentials in a form that is not understood.
    pub fn unauthorized(detail: impl Into<String>) -> ApiError {
        let mut e = Self::new(StatusCode::UNAUTHORIZED, "unauthorized", detail);
        e.header = Some((header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer")));
        e
    }
    /// Credentials given but not good for this.
    pub fn forbidden(detail: impl Into<String>) -> ApiError {
        Self::new(StatusCode::FORBIDDEN, "forbidden", detail)
    }
    pub fn payload_too_large(limit: usize) -> ApiError {
        Self::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            "payload_too_large",
            format!("the request body is larger than the limit of {limit} bytes"),
        )
    }
    /// Fewer base persons than `what` needs; the detail says what needed them.
    pub fn insufficient_base_persons(what: &str, got: usize, need: usize) -> ApiError {
        Self::new(
            StatusCode::CONFLICT,
            "insufficient_base_persons",
            format!("{what} needs at least {need} base persons; the server has {got}"),
        )
    }
    /// More WebSocket sessions than `--max-sessions`.
    pub fn too_many_sessions(max: usize) -> ApiError {
        let mut e = Self::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "too_many_sessions",
            format!("the server already has its maximum of {max} streaming sessions"),
        );
        e.header = Some((header::RETRY_AFTER, HeaderValue::from_static("1")));
        e
    }
    pub fn unavailable(detail: impl Into<String>) -> ApiError {
        Self::new(StatusCode::SERVICE_UNAVAILABLE, "unavailable", detail)
    }
    /// A fault of the server: the cause is logged with its chain, the client only
    /// learns that it happened.
    pub fn internal(context: &str, err: &(dyn std::error::Error + 'static)) -> ApiError {
        let mut chain = err.to_string();
        let mut source = err.source();
        while let Some(s) = source {
            chain.push_str(": ");
            chain.push_str(&s.to_string());
            source = s.source();
        }
        tracing::error!(error = %chain, "{context}");
        Self::new(
            StatusCode::INTERNAL_SERVER_ERROR,
            "internal",
            "the server failed to handle this request; the cause is in its log",
        )
    }
}

impl std::fmt::Display for ApiError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} ({}): {}",
            self.code,
            self.status.as_u16(),
            self.detail
        )
    }
}

impl std::error::Error for ApiError {}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let body = Problem {
            type_: format!("urn:handfit:problem:{}", self.code),
            title: title(self.code),
            status: self.status.as_u16(),
            detail: &self.detail,
            code: self.code,
        };
        let bytes = serde_json::to_vec(&body).unwrap_or_default();
        let mut res = (
            self.status,
            [(header::CONTENT_TYPE, HeaderValue::from_static(PROBLEM_JSON))],
            bytes,
        )
            .into_response();
        if let Some((name, value)) = self.header {
            res.headers_mut().insert(name, value);
        }
        res.extensions_mut().insert(ProblemCode(self.code));
        res
    }
}

impl From<crate::store::StoreError> for ApiError {
    fn from(e: crate::store::StoreError) -> ApiError {
        use crate::store::StoreError;
        match &e {
            StoreError::DuplicateName(_) | StoreError::DuplicateHandSize { .. } => {
                ApiError::conflict(e.to_string())
            }
            _ => ApiError::internal("store", &e),
        }
    }
}

impl From<crate::estimation::EstimationError> for ApiError {
    /// Estimation errors met while handling a request are about its input; faults of
    /// stored data reach here as `StoreError` instead.
    fn from(e: crate::estimation::EstimationError) -> ApiError {
        use crate::estimation::EstimationError;
        match &e {
            EstimationError::InsufficientBasePersons { got, need } => {
                ApiError::insufficient_base_persons(PERSONALIZED, *got, *need)
            }
            EstimationError::EqualHandSizes { .. } => ApiError::conflict(e.to_string()),
            _ => ApiError::invalid_input(e.to_string()),
        }
    }
}
