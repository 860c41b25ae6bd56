//! The one vocabulary of errors a client can see: every stable `code` of a
//! problem+json answer and of a WebSocket error frame, with its HTTP status and title
//! ([`ProblemCode`]); a [`Problem`] (code, detail, retry hint) as every transport
//! writes it; and the one mapping of a problem to `application/problem+json`. REST
//! errors, stream refusals, error frames, the `handfit_errors` metric's labels and the
//! OpenAPI check all read this enum, so a code cannot exist in one place and not another.
use std::fmt;

/// A stable error code. The wire name ([`ProblemCode::as_str`]) never changes once
/// published; clients branch on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ProblemCode {
    /// Malformed or incomplete JSON, unknown fields or parameters, values of the wrong
    /// shape or out of range.
    InvalidInput,
    NotFound,
    /// A duplicate name or hand size, or base persons that do not make a model.
    Conflict,
    /// No credentials, or credentials in a form that is not understood.
    Unauthorized,
    /// Credentials given but not good for this.
    Forbidden,
    PayloadTooLarge,
    /// The request body did not arrive in time (`--body-read-timeout`) or came too
    /// slowly (`--body-min-rate`); the connection is closed after the answer.
    RequestTimeout,
    UnsupportedMediaType,
    MethodNotAllowed,
    /// Fewer base persons than the operation needs.
    InsufficientBasePersons,
    /// `--max-sessions` streaming sessions are live.
    TooManySessions,
    /// The server cannot answer now (database unreachable, shutting down); retrying
    /// later can help.
    Unavailable,
    /// A fault of the server; its cause is in the log, never in the answer.
    Internal,
    /// WebSocket only: the estimator refused a frame or produced no finite angles.
    EstimationFailed,
    /// Well-formed input whose data cannot be used: a measured hand size outside the
    /// human range, an enrollment trial the calibration's model cannot take.
    UnprocessableInput,
    /// The client has used up its allowance of an expensive operation (model fits,
    /// estimated frames); `Retry-After` says when the next one is allowed.
    RateLimited,
}

impl ProblemCode {
    /// Every code, for checks that each is documented and counted.
    pub const ALL: [ProblemCode; 16] = [
        ProblemCode::InvalidInput,
        ProblemCode::NotFound,
        ProblemCode::Conflict,
        ProblemCode::Unauthorized,
        ProblemCode::Forbidden,
        ProblemCode::PayloadTooLarge,
        ProblemCode::RequestTimeout,
        ProblemCode::UnsupportedMediaType,
        ProblemCode::MethodNotAllowed,
        ProblemCode::InsufficientBasePersons,
        ProblemCode::TooManySessions,
        ProblemCode::Unavailable,
        ProblemCode::Internal,
        ProblemCode::EstimationFailed,
        ProblemCode::UnprocessableInput,
        ProblemCode::RateLimited,
    ];

    /// The wire name: `code` of problem+json and of error frames, the metric label.
    pub const fn as_str(self) -> &'static str {
        match self {
            ProblemCode::InvalidInput => "invalid_input",
            ProblemCode::NotFound => "not_found",
            ProblemCode::Conflict => "conflict",
            ProblemCode::Unauthorized => "unauthorized",
            ProblemCode::Forbidden => "forbidden",
            ProblemCode::PayloadTooLarge => "payload_too_large",
            ProblemCode::RequestTimeout => "request_timeout",
            ProblemCode::UnsupportedMediaType => "unsupported_media_type",
            ProblemCode::MethodNotAllowed => "method_not_allowed",
            ProblemCode::InsufficientBasePersons => "insufficient_base_persons",
            ProblemCode::TooManySessions => "too_many_sessions",
            ProblemCode::Unavailable => "unavailable",
            ProblemCode::Internal => "internal",
            ProblemCode::EstimationFailed => "estimation_failed",
            ProblemCode::UnprocessableInput => "unprocessable_input",
            ProblemCode::RateLimited => "rate_limited",
        }
    }

    /// RFC 9457 `title`: the same for every occurrence of the code.
    pub const fn title(self) -> &'static str {
        match self {
            ProblemCode::InvalidInput => "Invalid input",
            ProblemCode::NotFound => "Not found",
            ProblemCode::Conflict => "Conflict",
            ProblemCode::Unauthorized => "Unauthorized",
            ProblemCode::Forbidden => "Forbidden",
            ProblemCode::PayloadTooLarge => "Payload too large",
            ProblemCode::RequestTimeout => "Request timeout",
            ProblemCode::UnsupportedMediaType => "Unsupported media type",
            ProblemCode::MethodNotAllowed => "Method not allowed",
            ProblemCode::InsufficientBasePersons => "Not enough base persons",
            ProblemCode::TooManySessions => "Too many sessions",
            ProblemCode::Unavailable => "Service unavailable",
            ProblemCode::Internal => "Internal error",
            ProblemCode::EstimationFailed => "Estimation failed",
            ProblemCode::UnprocessableInput => "Unprocessable input",
            ProblemCode::RateLimited => "Too many requests",
        }
    }

    /// The HTTP status a REST answer with this code has. `EstimationFailed` is sent in
    /// WebSocket error frames only; were it ever answered over REST it would be a 422.
    pub const fn status(self) -> u16 {
        match self {
            ProblemCode::InvalidInput => 400,
            ProblemCode::Unauthorized => 401,
            ProblemCode::Forbidden => 403,
            ProblemCode::NotFound => 404,
            ProblemCode::MethodNotAllowed => 405,
            ProblemCode::RequestTimeout => 408,
            ProblemCode::Conflict | ProblemCode::InsufficientBasePersons => 409,
            ProblemCode::PayloadTooLarge => 413,
            ProblemCode::UnsupportedMediaType => 415,
            ProblemCode::EstimationFailed | ProblemCode::UnprocessableInput => 422,
            ProblemCode::RateLimited => 429,
            ProblemCode::Internal => 500,
            ProblemCode::TooManySessions | ProblemCode::Unavailable => 503,
        }
    }

    /// `type` of problem+json.
    pub fn type_uri(self) -> String {
        format!("urn:handfit:problem:{}", self.as_str())
    }

    /// The code of a wire name, for clients and tests.
    pub fn parse(name: &str) -> Option<ProblemCode> {
        ProblemCode::ALL.into_iter().find(|c| c.as_str() == name)
    }
}

impl fmt::Display for ProblemCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// An error as a client sees it: its code, what is wrong, and whether waiting helps.
/// Made once from each layer's error (the service's `ServiceError::problem`) and
/// written by each transport in its own form (problem+json, an error frame).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    pub code: ProblemCode,
    /// What is wrong. For `internal`, a generic sentence: the cause is in the log.
    pub detail: String,
    /// Seconds after which trying again may succeed (`Retry-After`).
    pub retry_after_s: Option<u32>,
}

impl Problem {
    pub fn new(code: ProblemCode, detail: impl Into<String>) -> Problem {
        Problem {
            code,
            detail: detail.into(),
            retry_after_s: None,
        }
    }

    pub fn invalid_input(detail: impl Into<String>) -> Problem {
        Problem::new(ProblemCode::InvalidInput, detail)
    }

    /// The same problem with `what:` in front of its detail (e.g. which frame).
    pub fn context(mut self, what: impl fmt::Display) -> Problem {
        self.detail = format!("{what}: {}", self.detail);
        self
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.code, self.detail)
    }
}

impl std::error::Error for Problem {}

/// The media type of an error answer (RFC 9457).
pub const PROBLEM_JSON: &str = "application/problem+json";

/// Left in an error response's extensions, so the metrics layer counts errors by code
/// without parsing bodies.
#[derive(Debug, Clone, Copy)]
pub struct Answered(pub ProblemCode);

#[derive(serde::Serialize)]
struct ProblemBody<'a> {
    #[serde(rename = "type")]
    type_: String,
    title: &'a str,
    status: u16,
    detail: &'a str,
    code: &'a str,
}

/// The one place a problem becomes an HTTP answer: `application/problem+json` with its
/// status, `WWW-Authenticate` for 401 and `Retry-After` when waiting helps.
impl axum::response::IntoResponse for Problem {
    fn into_response(self) -> axum::response::Response {
        use axum::http::{HeaderValue, StatusCode, header};
        let status =
            StatusCode::from_u16(self.code.status()).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
        let body = ProblemBody {
            type_: self.code.type_uri(),
            title: self.code.title(),
            status: status.as_u16(),
            detail: &bound_detail(&self.detail),
            code: self.code.as_str(),
        };
        // Plain strings and numbers always serialize.
        let bytes = serde_json::to_vec(&body).unwrap_or_default();
        let mut res = (
            status,
            [(header::CONTENT_TYPE, HeaderValue::from_static(PROBLEM_JSON))],
            bytes,
        )
            .into_response();
        let headers = res.headers_mut();
        if self.code == ProblemCode::Unauthorized {
            headers.insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        }
        if let Some(s) = self.retry_after_s {
            headers.insert(header::RETRY_AFTER, HeaderValue::from(s));
        }
        res.extensions_mut().insert(Answered(self.code));
        res
    }
}

/// Longest piece of client input (an id, a name) repeated in a detail, in characters.
pub const ECHO_MAX: usize = 64;

/// `text` as it may be repeated back to a client: at most [`ECHO_MAX`] characters,
/// with `…` when cut, so a huge id does not come back whole.
pub fn echo(text: &str) -> std::borrow::Cow<'_, str> {
    match text.char_indices().nth(ECHO_MAX) {
        None => std::borrow::Cow::Borrowed(text),
        Some((cut, _)) => std::borrow::Cow::Owned(format!("{}…", &text[..cut])),
    }
}

/// Longest detail sent, in characters: what a client needs to fix its request fits.
pub const DETAIL_MAX: usize = 1024;

/// A detail as it is sent: every quoted piece (`"…"` or `` `…` ``, where parsers and
/// checks repeat client input: a field name, a string value, a motion name) cut to
/// [`ECHO_MAX`] characters, and the whole to [`DETAIL_MAX`]. Both transports send
/// details through here, so no path repeats a huge input whole, whoever wrote the text.
pub fn bound_detail(detail: &str) -> std::borrow::Cow<'_, str> {
    use std::borrow::Cow;
    let mut out = String::with_capacity(detail.len().min(4 * DETAIL_MAX));
    let mut open: Option<char> = None;
    let mut escaped = false;
    let mut quoted = 0usize;
    for c in detail.chars() {
        match open {
            None => {
                if c == '"' || c == '`' {
                    open = Some(c);
                    quoted = 0;
                }
                out.push(c);
            }
            Some(q) => {
                let closing = !escaped && c == q;
                escaped = !escaped && c == '\\' && q == '"';
                if closing {
                    open = None;
                    out.push(c);
                    continue;
                }
                quoted += 1;
                if quoted <= ECHO_MAX {
                    out.push(c);
                } else if quoted == ECHO_MAX + 1 {
                    out.push('…');
                }
            }
        }
    }
    if let Some((cut, _)) = out.char_indices().nth(DETAIL_MAX) {
        out.truncate(cut);
        out.push('…');
    }
    if out == detail {
        Cow::Borrowed(detail)
    } else {
        Cow::Owned(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn details_repeat_input_only_in_short_pieces() {
        assert_eq!(bound_detail("unknown field `x`"), "unknown field `x`");
        let long = "y".repeat(5000);
        let text = format!("unknown field `{long}`, expected one of `a`");
        let d = bound_detail(&text);
        assert_eq!(
            d,
            format!(
                "unknown field `{}…`, expected one of `a`",
                "y".repeat(ECHO_MAX)
            )
        );
        let text = format!("invalid type: string \"{long}\" at line 1");
        let d = bound_detail(&text);
        assert!(d.ends_with("…\" at line 1"), "{d}");
        // An escaped quote inside a Debug string does not end it.
        let text = format!("motion \"a\\\"{long}\": bad");
        let d = bound_detail(&text);
        assert!(d.ends_with("…\": bad"), "{d}");
        let text = "z ".repeat(3000);
        let d = bound_detail(&text);
        assert_eq!(d.chars().count(), DETAIL_MAX + 1);
    }

    #[test]
    fn wire_names_are_unique_and_parse_back() {
        let mut names: Vec<&str> = ProblemCode::ALL.iter().map(|c| c.as_str()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), ProblemCode::ALL.len());
        for c in ProblemCode::ALL {
            assert_eq!(ProblemCode::parse(c.as_str()), Some(c));
            assert!(!c.title().is_empty());
            assert!((400..600).contains(&c.status()), "{c}");
        }
        assert_eq!(ProblemCode::parse("nope"), None);
    }

    /// The API guide's table of codes holds every code with its status, and no other.
    #[test]
    fn the_api_guide_lists_every_code_with_its_status() {
        let guide = include_str!("../docs/api.md");
        let rows: Vec<(String, u16)> = guide
            .lines()
            .skip_while(|l| !l.starts_with("| `code` | Status |"))
            .skip(2)
            .take_while(|l| l.starts_with("| `"))
            .map(|l| {
                let cells: Vec<&str> = l.split('|').map(str::trim).collect();
                (
                    cells[1].trim_matches('`').to_string(),
                    cells[2].parse().unwrap(),
                )
            })
            .collect();
        let mut ours: Vec<(String, u16)> = ProblemCode::ALL
            .iter()
            .map(|c| (c.as_str().to_string(), c.status()))
            .collect();
        let mut listed = rows.clone();
        ours.sort();
        listed.sort();
        assert_eq!(listed, ours);
    }

    #[test]
    fn echoed_input_is_cut() {
        assert_eq!(echo("abc"), "abc");
        let long = "é".repeat(5000);
        let e = echo(&long);
        assert_eq!(e.chars().count(), ECHO_MAX + 1);
        assert!(e.ends_with('…'));
    }

    /// Every code a client can meet is documented in `openapi.yaml` (as the
    /// `ProblemCode` schema's enum), and nothing else is.
    #[test]
    fn openapi_lists_exactly_these_codes() {
        let spec: serde_yaml_ng::Value =
            serde_yaml_ng::from_str(include_str!("../openapi.yaml")).unwrap();
        let listed: Vec<String> =
            spec["components"]["schemas"]["Problem"]["properties"]["code"]["enum"]
                .as_sequence()
                .expect("Problem.code has an enum")
                .iter()
                .map(|v| v.as_str().unwrap().to_string())
                .collect();
        let ours: Vec<String> = ProblemCode::ALL
            .iter()
            .map(|c| c.as_str().to_string())
            .collect();
        assert_eq!(listed, ours);
    }
}
