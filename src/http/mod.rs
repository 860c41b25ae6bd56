//! REST: the routes, their extractors, and the one mapping of errors to
//! problem+json ([`ApiError`]). Handlers are thin: they turn requests into calls of
//! the service ([`crate::service`]) and its answers into responses.
//!
//! The routes live in one table (`route_table`): the REST router is built from it and
//! the server's route list (which the OpenAPI test checks against `openapi.yaml`) reads
//! it, so the two cannot drift apart.
mod auth;
mod base_persons;
pub mod body;
mod calibrations;
mod clients;
mod error;
pub mod extract;
mod limits;
mod ops;
mod sessions;

pub use auth::{Admin, Client};
pub use error::{Answered, ApiError, PROBLEM_JSON};
pub use limits::rate_limited_routes;

use crate::problem::ProblemCode;
use crate::state::AppState;
use axum::Router;
use axum::body::Body;
use axum::extract::{Request, State};
use axum::handler::Handler;
use axum::http::{HeaderValue, Method, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::routing::{MethodFilter, MethodRouter, on};
use std::collections::BTreeMap;
use std::time::Duration;

struct RouteDef {
    method: Method,
    path: &'static str,
    handler: MethodRouter<AppState>,
}

/// A route that reads no query: any query parameter is refused (400), as
/// `openapi.yaml` promises for every route, rather than silently ignored.
fn route<H, T>(method: Method, path: &'static str, handler: H) -> RouteDef
where
    H: Handler<T, AppState>,
    T: 'static,
{
    let mut r = route_with_query(method, path, handler);
    r.handler = r.handler.layer(axum::middleware::from_fn(refuse_query));
    r
}

/// A route whose handler reads its query with [`extract::Query`], whose type refuses
/// unknown parameters.
fn route_with_query<H, T>(method: Method, path: &'static str, handler: H) -> RouteDef
where
    H: Handler<T, AppState>,
    T: 'static,
{
    let filter = MethodFilter::try_from(method.clone()).expect("a standard method");
    RouteDef {
        method,
        path,
        handler: on(filter, handler),
    }
}

/// Refuses a request to a route that takes no query parameters when it has some,
/// naming them (names only: a value may be a token).
pub(crate) async fn refuse_query(req: Request, next: Next) -> Response {
    let names: Vec<&str> = req
        .uri()
        .query()
        .unwrap_or("")
        .split('&')
        .filter(|p| !p.is_empty())
        .map(|p| p.split_once('=').map_or(p, |(name, _)| name))
        .collect();
    if names.is_empty() {
        return next.run(req).await;
    }
    let listed: Vec<String> = names.iter().map(|n| format!("`{n}`")).collect();
    ApiError::invalid_input(format!(
        "unknown query parameter {}: {} {} takes no query parameters",
        crate::problem::echo(&listed.join(", ")),
        req.method(),
        crate::problem::echo(req.uri().path())
    ))
    .into_response()
}

fn route_table() -> Vec<RouteDef> {
    vec![
        route(Method::GET, "/healthz", ops::healthz),
        route(Method::GET, "/readyz", ops::readyz),
        route(Method::GET, "/metrics", ops::metrics),
        route(Method::GET, "/v1/base-persons", base_persons::list),
        route(Method::POST, "/v1/base-persons", base_persons::create),
        route(Method::GET, "/v1/base-persons/{id}", base_persons::get),
        route(Method::PUT, "/v1/base-persons/{id}", base_persons::replace),
        route(Method::PATCH, "/v1/base-persons/{id}", base_persons::patch),
        route(
            Method::DELETE,
            "/v1/base-persons/{id}",
            base_persons::delete,
        ),
        route_with_query(
            Method::GET,
            "/v1/base-persons/{a}/covariance-test/{b}",
            base_persons::get_covariance_test,
        ),
        route(
            Method::GET,
            "/v1/hand-size-model",
            base_persons::get_hand_size_model,
        ),
        route_with_query(Method::GET, "/v1/calibrations", calibrations::list),
        route(Method::POST, "/v1/calibrations", calibrations::create),
        route(Method::GET, "/v1/calibrations/{id}", calibrations::get),
        route(
            Method::DELETE,
            "/v1/calibrations/{id}",
            calibrations::delete,
        ),
        route(
            Method::POST,
            "/v1/calibrations/{id}/estimate",
            calibrations::estimate,
        ),
        route(
            Method::POST,
            "/v1/calibrations/{id}/enrollment",
            calibrations::enroll,
        ),
        route(
            Method::POST,
            "/v1/calibrations/{id}/stream-tickets",
            calibrations::stream_ticket,
        ),
        route_with_query(Method::GET, "/v1/sessions", sessions::list),
        route(Method::DELETE, "/v1/users/{user}", calibrations::erase_user),
        route(Method::GET, "/v1/clients", clients::list),
        route(Method::POST, "/v1/clients", clients::create),
        route(Method::GET, "/v1/clients/{id}", clients::get),
        route(Method::DELETE, "/v1/clients/{id}", clients::delete),
        route(Method::POST, "/v1/clients/{id}/tokens", clients::draw_token),
        route(
            Method::DELETE,
            "/v1/clients/{id}/tokens/{token_id}",
            clients::revoke_token,
        ),
        route_with_query(Method::GET, "/v1/audit", clients::audit),
    ]
}

/// Every `(method, path)` of the REST table, in axum's `{param}` path syntax.
pub fn route_list() -> Vec<(Method, &'static str)> {
    route_table()
        .into_iter()
        .map(|r| (r.method, r.path))
        .collect()
}

/// The REST routes (the server's router adds streaming, fallbacks and layers).
pub fn routes() -> Router<AppState> {
    let mut by_path: BTreeMap<&'static str, MethodRouter<AppState>> = BTreeMap::new();
    for r in route_table() {
        let merged = match by_path.remove(r.path) {
            Some(existing) => existing.merge(r.handler),
            None => r.handler,
        };
        by_path.insert(r.path, merged);
    }
    let mut router = Router::new();
    for (path, handler) in by_path {
        router = router.route(path, handler);
    }
    router
}

/// CORS for the allowed browser origins, if any (preflights answered by it).
pub fn cors(origins: &[crate::config::Origin]) -> Option<tower_http::cors::CorsLayer> {
    if origins.is_empty() {
        return None;
    }
    let origins: Vec<HeaderValue> = origins
        .iter()
        .filter_map(|o| HeaderValue::from_str(o.as_str()).ok())
        .collect();
    Some(
        tower_http::cors::CorsLayer::new()
            .allow_origin(origins)
            .allow_methods([
                Method::GET,
                Method::POST,
                Method::PUT,
                Method::PATCH,
                Method::DELETE,
            ])
            .allow_headers([
                header::AUTHORIZATION,
                header::CONTENT_TYPE,
                header::HeaderName::from_static(extract::IDEMPOTENCY_KEY),
            ])
            .expose_headers([
                header::LOCATION,
                header::RETRY_AFTER,
                header::HeaderName::from_static(extract::IDEMPOTENT_REPLAYED),
            ])
            .max_age(Duration::from_secs(600)),
    )
}

/// The answer to a path no route serves.
pub async fn no_route(method: Method, uri: axum::http::Uri) -> ApiError {
    ApiError::new(
        ProblemCode::NotFound,
        format!("no route {method} {}", crate::problem::echo(uri.path())),
    )
}

/// Error responses made outside our handlers (axum's 405, tower-http's 413, the
/// WebSocket upgrade's own rejections) become problem+json too; every error answered
/// is counted by code.
pub async fn problem_responses(
    State(state): State<AppState>,
    req: Request,
    next: Next,
) -> Response {
    let res = next.run(req).await;
    let status = res.status();
    if !(status.is_client_error() || status.is_server_error()) {
        return res;
    }
    if let Some(Answered(code)) = res.extensions().get::<Answered>() {
        state.metrics.error(*code);
        return res;
    }
    let err = match status {
        StatusCode::PAYLOAD_TOO_LARGE => ApiError::payload_too_large(state.config.body_limit),
        StatusCode::METHOD_NOT_ALLOWED => ApiError::new(
            ProblemCode::MethodNotAllowed,
            "this route does not answer that method",
        ),
        _ => {
            let code = if status.is_server_error() {
                ProblemCode::Internal
            } else {
                ProblemCode::InvalidInput
            };
            let body = axum::body::to_bytes(res.into_body(), 4096)
                .await
                .unwrap_or_default();
            let text = String::from_utf8_lossy(&body).trim().to_string();
            let detail = if text.is_empty() || code == ProblemCode::Internal {
                status.canonical_reason().unwrap_or("error").to_string()
            } else {
                text
            };
            ApiError::new(code, detail)
        }
    };
    state.metrics.error(err.code());
    err.into_response()
}

/// An empty `204 No Content`.
pub fn no_content() -> Response {
    (StatusCode::NO_CONTENT, Body::empty()).into_response()
}
