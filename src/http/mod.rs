//! REST routes, extractors and the one mapping of errors to problem+json.
//!
//! The routes live in one table ([`route_table`]): the router is built from it and
//! [`route_list`] (which the OpenAPI test checks against `openapi.yaml`) reads it, so the
//! two cannot drift apart.
mod auth;
mod base_persons;
mod calibrations;
mod error;
pub mod extract;
pub mod input;
mod ops;
mod sessions;

pub use auth::{Admin, Client, check_admin, check_client_token};
pub use calibrations::unknown_calibration;
pub use error::{ApiError, PROBLEM_JSON, ProblemCode};
pub use input::{validate_profile, validate_recording};

use crate::app::AppState;
use axum::Router;
use axum::body::Body;
use axum::extract::{DefaultBodyLimit, Request, State};
use axum::handler::Handler;
use axum::http::{HeaderValue, Method, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::routing::{MethodFilter, MethodRouter, on};
use std::collections::BTreeMap;
use std::time::Duration;

/// The streaming route, served by [`crate::ws::routes`].
pub const STREAM_PATH: &str = "/v1/calibrations/{id}/stream";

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
async fn refuse_query(req: Request, next: Next) -> Response {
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
        listed.join(", "),
        req.method(),
        req.uri().path()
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
        route_with_query(Method::GET, "/v1/sessions", sessions::list),
    ]
}

/// Every `(method, path)` the server answers, the WebSocket route included, in axum's
/// `{param}` path syntax.
pub fn route_list() -> Vec<(Method, &'static str)> {
    let mut list: Vec<_> = route_table()
        .into_iter()
        .map(|r| (r.method, r.path))
        .collect();
    list.push((Method::GET, STREAM_PATH));
    list
}

/// The whole router: REST table, streaming routes, fallbacks and layers.
pub fn router(state: AppState) -> Router {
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
    let config = state.config.clone();
    let router = router
        .merge(crate::ws::routes())
        .fallback(no_route)
        .layer(DefaultBodyLimit::disable())
        .layer(tower_http::limit::RequestBodyLimitLayer::new(
            config.body_limit,
        ))
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            problem_responses,
        ))
        .layer(axum::Extension(extract::BodyLimit(config.body_limit)));
    let router = match cors(&config.allowed_origins) {
        Some(cors) => router.layer(cors),
        None => router,
    };
    router
        .layer(
            tower_http::trace::TraceLayer::new_for_http()
                .make_span_with(|req: &Request| {
                    // The path only: a query may carry a token.
                    tracing::info_span!("request", method = %req.method(), path = %req.uri().path())
                })
                .on_request(())
                .on_response(
                    tower_http::trace::DefaultOnResponse::new()
                        .level(tracing::Level::INFO)
                        .latency_unit(tower_http::LatencyUnit::Micros),
                )
                .on_failure(()),
        )
        .with_state(state)
}

fn cors(origins: &[String]) -> Option<tower_http::cors::CorsLayer> {
    if origins.is_empty() {
        return None;
    }
    let origins: Vec<HeaderValue> = origins
        .iter()
        .filter_map(|o| HeaderValue::from_str(o).ok())
        .collect();
    Some(
        tower_http::cors::CorsLayer::new()
            .allow_origin(origins)
            .allow_methods([Method::GET, Method::POST, Method::PUT, Method::DELETE])
            .allow_headers([header::AUTHORIZATION, header::CONTENT_TYPE])
            .expose_headers([header::LOCATION])
            .max_age(Duration::from_secs(600)),
    )
}

async fn no_route(method: Method, uri: axum::http::Uri) -> ApiError {
    ApiError::not_found(format!("no route {method} {}", uri.path()))
}

/// Error responses made outside our handlers (axum's 405, tower-http's 413, the
/// WebSocket upgrade's own rejections) become problem+json too; every error answered
/// is counted by code.
async fn problem_responses(State(state): State<AppState>, req: Request, next: Next) -> Response {
    let res = next.run(req).await;
    let status = res.status();
    if status.is_client_error() || status.is_server_error() {
        if let Some(ProblemCode(code)) = res.extensions().get::<ProblemCode>() {
            state.metrics.error(code);
            return res;
        }
        let err = match status {
            StatusCode::PAYLOAD_TOO_LARGE => ApiError::payload_too_large(state.config.body_limit),
            StatusCode::METHOD_NOT_ALLOWED => ApiError::new(
                status,
                "method_not_allowed",
                "this route does not answer that method",
            ),
            _ => {
                let code = if status.is_server_error() {
                    "internal"
                } else {
                    "invalid_input"
                };
                let body = axum::body::to_bytes(res.into_body(), 4096)
                    .await
                    .unwrap_or_default();
                let text = String::from_utf8_lossy(&body).trim().to_string();
                let detail = if text.is_empty() {
                    status.canonical_reason().unwrap_or("error").to_string()
                } else {
                    text
                };
                ApiError::new(status, code, detail)
            }
        };
        state.metrics.error(err.code());
        return err.into_response();
    }
    res
}

/// An empty `204 No Content`.
pub fn no_content() -> Response {
    (StatusCode::NO_CONTENT, Body::empty()).into_response()
}

#[cfg(test)]
mod tests {
    use super::*;
    use tower::ServiceExt;

    async fn app() -> (Router, tempfile::TempDir) {
        let dir = tempfile::tempdir().unwrap();
        let url = format!("sqlite://{}", dir.path().join("t.db").display());
        let mut config = crate::config::Config::new("127.0.0.1:0".parse().unwrap(), url, "adm");
        config.load_default_profiles = false;
        let state = AppState::open(config).await.unwrap();
        (router(state), dir)
    }

    async fn get(app: &Router, uri: &str) -> (u16, String) {
        let req = Request::get(uri)
            .header(header::AUTHORIZATION, "Bearer adm")
            .body(Body::empty())
            .unwrap();
        let res = app.clone().oneshot(req).await.unwrap();
        let status = res.status().as_u16();
        let body = axum::body::to_bytes(res.into_body(), 1 << 20)
            .await
            .unwrap();
        (status, String::from_utf8_lossy(&body).into_owned())
    }

    #[tokio::test]
    async fn unknown_query_parameters_are_refused_on_every_route() {
        let (app, _dir) = app().await;
        for uri in [
            "/healthz?x=1",
            "/v1/base-persons?x=1",
            "/v1/base-persons/abc?verbose",
            "/v1/hand-size-model?a=1&b=2",
            "/v1/calibrations/abc?x=1",
            "/v1/calibrations?user=u&x=1",
            "/v1/sessions?x=1",
            "/v1/base-persons/a/covariance-test/b?beta=0.1",
        ] {
            let (status, body) = get(&app, uri).await;
            assert_eq!(status, 400, "{uri}: {body}");
            assert!(body.contains("\"code\":\"invalid_input\""), "{uri}: {body}");
        }
        let (_, body) = get(&app, "/v1/base-persons?token=secret&x").await;
        assert!(
            body.contains("`token`, `x`") && !body.contains("secret"),
            "names the parameters, not their values: {body}"
        );
        for uri in [
            "/v1/base-persons",
            "/v1/base-persons?",
            "/v1/calibrations?user=u&limit=5",
            "/v1/sessions?limit=5",
        ] {
            let (status, body) = get(&app, uri).await;
            assert_eq!(status, 200, "{uri}: {body}");
        }
    }

    /// The error responses `openapi.yaml` lists for each operation cover what every
    /// route of that kind can answer, and name components that exist.
    #[test]
    fn the_spec_lists_the_errors_each_operation_can_answer() {
        let spec: serde_yaml_ng::Value =
            serde_yaml_ng::from_str(include_str!("../../openapi.yaml")).unwrap();
        let components = &spec["components"]["responses"];
        let mut checked = 0;
        for (method, path) in route_list() {
            let op = &spec["paths"][path][method.as_str().to_ascii_lowercase().as_str()];
            let responses = op["responses"].as_mapping().expect(path);
            let listed: Vec<&str> = responses.keys().filter_map(|k| k.as_str()).collect();
            let mut need = vec!["400"]; // unknown query parameters, on every route
            let security = format!("{:?}", op["security"]);
            if security.contains("admin") || security.contains("client") {
                need.extend(["401", "403"]);
            }
            if !op["requestBody"].is_null() {
                need.extend(["413", "415"]);
            }
            for code in need {
                assert!(
                    listed.contains(&code),
                    "{method} {path} does not list {code}"
                );
            }
            for (code, r) in responses {
                if let Some(target) = r["$ref"].as_str() {
                    let name = target.trim_start_matches("#/components/responses/");
                    assert!(
                        !components[name].is_null(),
                        "{method} {path} {code:?}: no component {name}"
                    );
                }
            }
            checked += 1;
        }
        assert!(checked >= 17, "{checked}");
    }
}
