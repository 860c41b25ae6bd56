//! The web admin panel and the discovery routes. All of them are `GET`, need no token
//! and take no query parameters:
//!
//! - `/`: a page linking the panel, the health routes and the contract, or, for
//!   `Accept: application/json`, the same links as a JSON index;
//! - `/openapi.yaml`: the contract this server implements, the repository's file
//!   embedded at build time;
//! - `/docs`: that contract's operations as a page ([`docs`]);
//! - `/admin` (redirects to `/admin/`), `/admin/` and `/admin/{file}`: the panel, plain
//!   HTML, CSS and JavaScript modules from `src/admin/assets/`, embedded so that a bare
//!   binary and the container serve the same files;
//! - `/admin/recordings` and `/admin/recordings/{file}`: the bundled
//!   `profiles/*.recording.json`, embedded too, which the panel's live view streams.
//!
//! The panel asks for the admin token in the page, keeps it in `sessionStorage` and
//! sends it only in the `Authorization` header of calls to the public REST API; it uses
//! no route of its own beyond these static files.
//!
//! Every answer carries the headers of `security_headers`: a Content-Security-Policy
//! that allows scripts, styles and connections from this origin only (no inline script
//! or style anywhere) and no framing, `X-Content-Type-Options: nosniff`, and no referrer.
pub mod docs;

use crate::http::ApiError;
use crate::problem::ProblemCode;
use crate::state::AppState;
use axum::Router;
use axum::extract::Path;
use axum::http::{HeaderMap, HeaderValue, Method, StatusCode, header};
use axum::middleware;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use include_dir::{Dir, include_dir};

/// The panel's files (the shell `app.js`, one module a page, such as `clients.js` and
/// `audit.js`, and the shared `api.js` and `ui.js`). Flat: one folder, so
/// `/admin/{file}` names each. Cargo rebuilds when one of them changes, but not when a
/// file is added: touch this file then.
static ASSETS: Dir<'_> = include_dir!("$CARGO_MANIFEST_DIR/src/admin/assets");
/// The contract, served as it is in the repository.
pub const OPENAPI_YAML: &str = include_str!("../../openapi.yaml");

use crate::service::bundled::{RECORDING_SUFFIX, embedded};

/// Scripts, styles, images and connections (fetch and WebSocket) from this origin only;
/// no inline script or style, no plugins, no framing by any page.
pub const CONTENT_SECURITY_POLICY: &str = "default-src 'none'; script-src 'self'; \
     style-src 'self'; img-src 'self' data:; connect-src 'self'; form-action 'self'; \
     base-uri 'none'; frame-ancestors 'none'";

/// The paths served here, each for `GET` (axum also answers `HEAD`), in axum's path
/// syntax; [`crate::http::route_list`] adds them to the routes checked against
/// `openapi.yaml`.
pub const PATHS: [&str; 8] = [
    "/",
    "/openapi.yaml",
    "/docs",
    "/admin",
    "/admin/",
    "/admin/{file}",
    "/admin/recordings",
    "/admin/recordings/{file}",
];

/// Every `(method, path)` of [`routes`].
pub fn route_list() -> Vec<(Method, &'static str)> {
    PATHS.iter().map(|p| (Method::GET, *p)).collect()
}

/// The panel's and the discovery routes, merged into the server's router.
pub fn routes() -> Router<AppState> {
    Router::new()
        .route("/", get(index))
        .route("/openapi.yaml", get(openapi))
        .route("/docs", get(docs_page))
        .route("/admin", get(to_panel))
        .route("/admin/", get(panel))
        .route("/admin/{file}", get(asset))
        .route("/admin/recordings", get(recordings))
        .route("/admin/recordings/{file}", get(recording))
        .route_layer(middleware::from_fn(crate::http::refuse_query))
        .layer(middleware::map_response(security_headers))
}

/// Adds the security headers to every answer of these routes.
async fn security_headers(mut res: Response) -> Response {
    let h = res.headers_mut();
    h.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(CONTENT_SECURITY_POLICY),
    );
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    // For browsers that predate `frame-ancestors`.
    h.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    h.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("no-referrer"),
    );
    // Revalidate each time: a new binary's panel is seen at once.
    h.entry(header::CACHE_CONTROL)
        .or_insert(HeaderValue::from_static("no-cache"));
    res
}

fn content_type(name: &str) -> &'static str {
    match name.rsplit_once('.').map(|(_, ext)| ext) {
        Some("html") => "text/html; charset=utf-8",
        Some("css") => "text/css; charset=utf-8",
        Some("js") => "text/javascript; charset=utf-8",
        Some("json") => "application/json",
        Some("svg") => "image/svg+xml",
        Some("png") => "image/png",
        Some("yaml") => "application/yaml",
        _ => "application/octet-stream",
    }
}

fn file_response(name: &str, body: &'static [u8]) -> Response {
    ([(header::CONTENT_TYPE, content_type(name))], body).into_response()
}

/// The links of the index, as `(key, path, what it is)`.
const LINKS: [(&str, &str, &str); 7] = [
    ("admin", "/admin/", "the admin panel"),
    ("docs", "/docs", "the API's operations"),
    ("openapi", "/openapi.yaml", "the API contract (OpenAPI 3.1)"),
    ("health", "/healthz", "liveness"),
    ("ready", "/readyz", "readiness (the database answers)"),
    ("metrics", "/metrics", "metrics (OpenMetrics text)"),
    (
        "api",
        "/v1/base-persons",
        "the REST API, starting with base persons",
    ),
];

async fn index(headers: HeaderMap) -> Response {
    let vary = [(header::VARY, "Accept")];
    if prefers_json(&headers) {
        let links: serde_json::Map<String, serde_json::Value> = LINKS
            .iter()
            .map(|(k, path, _)| (k.to_string(), serde_json::Value::from(*path)))
            .collect();
        let body = serde_json::json!({
            "name": "handfit",
            "version": env!("CARGO_PKG_VERSION"),
            "links": links,
        });
        return (vary, axum::Json(body)).into_response();
    }
    let items: String = LINKS
        .iter()
        .map(|(_, path, what)| {
            format!("<li><a href=\"{path}\"><code>{path}</code></a>: {what}</li>\n")
        })
        .collect();
    let page = format!(
        "<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>handfit</title>\n<link rel=\"icon\" href=\"/admin/icon.svg\" type=\"image/svg+xml\">\n<link rel=\"stylesheet\" href=\"/admin/style.css\">\n\
         </head>\n<body class=\"plain\">\n<main>\n<h1>handfit {version}</h1>\n\
         <p>A calibration and estimation server that turns a five-sensor data glove into \
         fifteen finger joint angles, adapted to each user's hand size.</p>\n\
         <ul class=\"links\">\n{items}</ul>\n\
         <p>The same links as JSON: <code>curl -H 'Accept: application/json' /</code>.</p>\n\
         </main>\n</body>\n</html>\n",
        version = env!("CARGO_PKG_VERSION"),
    );
    (
        vary,
        [(header::CONTENT_TYPE, "text/html; charset=utf-8")],
        page,
    )
        .into_response()
}

/// True when the `Accept` header ranks JSON above HTML (each type takes the quality of
/// the most specific range that matches it; a tie, or no header, gives HTML).
fn prefers_json(headers: &HeaderMap) -> bool {
    let Some(accept) = headers.get(header::ACCEPT).and_then(|v| v.to_str().ok()) else {
        return false;
    };
    let quality = |ty: &str, sub: &str| -> f32 {
        let mut best: Option<(u8, f32)> = None;
        for range in accept.split(',') {
            let mut parts = range.split(';').map(str::trim);
            let Some((t, s)) = parts.next().and_then(|m| m.split_once('/')) else {
                continue;
            };
            let specificity = match (t, s) {
                _ if t.eq_ignore_ascii_case(ty) && s.eq_ignore_ascii_case(sub) => 3,
                _ if t.eq_ignore_ascii_case(ty) && s == "*" => 2,
                ("*", "*") => 1,
                _ => continue,
            };
            let q = parts
                .filter_map(|p| p.strip_prefix("q="))
                .find_map(|v| v.parse::<f32>().ok())
                .unwrap_or(1.0);
            if best.is_none_or(|(sp, _)| specificity > sp) {
                best = Some((specificity, q));
            }
        }
        best.map_or(0.0, |(_, q)| q)
    };
    quality("application", "json") > quality("text", "html")
}

async fn openapi() -> Response {
    file_response("openapi.yaml", OPENAPI_YAML.as_bytes())
}

async fn docs_page() -> Result<Response, ApiError> {
    match docs::page() {
        Ok(html) => Ok((
            [(header::CONTENT_TYPE, "text/html; charset=utf-8")],
            html.as_str(),
        )
            .into_response()),
        Err(e) => Err(ApiError::new(
            ProblemCode::Internal,
            format!("the embedded contract cannot be read: {e}"),
        )),
    }
}

async fn to_panel() -> Response {
    (
        StatusCode::PERMANENT_REDIRECT,
        [(header::LOCATION, "/admin/")],
    )
        .into_response()
}

async fn panel() -> Result<Response, ApiError> {
    asset(Path("index.html".to_string())).await
}

async fn asset(Path(name): Path<String>) -> Result<Response, ApiError> {
    ASSETS
        .get_file(&name)
        .filter(|_| !name.contains('/'))
        .map(|f| file_response(&name, f.contents()))
        .ok_or_else(|| {
            ApiError::new(
                ProblemCode::NotFound,
                format!("the admin panel has no file {name:?}"),
            )
        })
}

/// `{"recordings": [{"file", "name", "bytes"}]}`: what `/admin/recordings/{file}`
/// serves; `name` is the file name without `.recording.json`.
async fn recordings() -> Response {
    let list: Vec<serde_json::Value> = embedded(RECORDING_SUFFIX)
        .into_iter()
        .map(|(file, contents)| {
            serde_json::json!({
                "file": file,
                "name": file.trim_end_matches(RECORDING_SUFFIX),
                "bytes": contents.len(),
            })
        })
        .collect();
    axum::Json(serde_json::json!({ "recordings": list })).into_response()
}

async fn recording(Path(file): Path<String>) -> Result<Response, ApiError> {
    embedded(RECORDING_SUFFIX)
        .into_iter()
        .find(|(name, _)| *name == file)
        .map(|(name, contents)| file_response(name, contents.as_bytes()))
        .ok_or_else(|| {
            ApiError::new(
                ProblemCode::NotFound,
                format!("no bundled recording {file:?}"),
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::body::Body;
    use axum::extract::Request;
    use tower::ServiceExt;

    async fn app() -> (Router, tempfile::TempDir) {
        let (state, dir) = AppState::scratch().await;
        (crate::app::router(state), dir)
    }

    async fn get(
        app: &Router,
        uri: &str,
        accept: Option<&str>,
    ) -> (StatusCode, HeaderMap, Vec<u8>) {
        let mut req = Request::get(uri);
        if let Some(a) = accept {
            req = req.header(header::ACCEPT, a);
        }
        let res = app
            .clone()
            .oneshot(req.body(Body::empty()).unwrap())
            .await
            .unwrap();
        let status = res.status();
        let headers = res.headers().clone();
        let body = axum::body::to_bytes(res.into_body(), 16 << 20)
            .await
            .unwrap();
        (status, headers, body.to_vec())
    }

    #[tokio::test]
    async fn serves_the_contract_exactly_as_the_file_in_the_repository() {
        let (app, _dir) = app().await;
        let (status, headers, body) = get(&app, "/openapi.yaml", None).await;
        assert_eq!(status, 200);
        assert_eq!(headers[header::CONTENT_TYPE], "application/yaml");
        let file = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi.yaml")).unwrap();
        assert!(body == file, "GET /openapi.yaml differs from openapi.yaml");
    }

    #[tokio::test]
    async fn the_index_is_a_page_for_browsers_and_json_when_asked() {
        let (app, _dir) = app().await;
        for accept in [
            None,
            Some("*/*"),
            Some("text/html,application/xhtml+xml,application/xml;q=0.9,*/*;q=0.8"),
            Some("application/json;q=0.5, text/html"),
        ] {
            let (status, headers, body) = get(&app, "/", accept).await;
            assert_eq!(status, 200);
            assert_eq!(
                headers[header::CONTENT_TYPE],
                "text/html; charset=utf-8",
                "{accept:?}"
            );
            assert_eq!(headers[header::VARY], "Accept");
            let text = String::from_utf8(body).unwrap();
            for (_, path, _) in LINKS {
                assert!(text.contains(&format!("href=\"{path}\"")), "{path}");
            }
        }
        for accept in [
            "application/json",
            "application/json, text/html;q=0.9",
            "application/*",
        ] {
            let (status, headers, body) = get(&app, "/", Some(accept)).await;
            assert_eq!(status, 200);
            assert_eq!(
                headers[header::CONTENT_TYPE],
                "application/json",
                "{accept}"
            );
            let v: serde_json::Value = serde_json::from_slice(&body).unwrap();
            assert_eq!(v["links"]["admin"], "/admin/");
            assert_eq!(v["links"]["openapi"], "/openapi.yaml");
            assert_eq!(v["links"]["health"], "/healthz");
            assert_eq!(v["version"], env!("CARGO_PKG_VERSION"));
        }
    }

    #[tokio::test]
    async fn every_answer_carries_the_security_headers() {
        let (app, _dir) = app().await;
        for uri in [
            "/",
            "/docs",
            "/openapi.yaml",
            "/admin/",
            "/admin/app.js",
            "/admin/style.css",
            "/admin/recordings",
            "/admin/no-such-file.js",
        ] {
            let (_, headers, _) = get(&app, uri, None).await;
            let csp = headers[header::CONTENT_SECURITY_POLICY].to_str().unwrap();
            assert!(csp.contains("script-src 'self'"), "{uri}: {csp}");
            assert!(csp.contains("frame-ancestors 'none'"), "{uri}: {csp}");
            assert!(!csp.contains("unsafe-inline"), "{uri}: {csp}");
            assert_eq!(headers[header::X_CONTENT_TYPE_OPTIONS], "nosniff", "{uri}");
        }
    }

    #[tokio::test]
    async fn the_panel_and_its_files_are_served_with_their_types() {
        let (app, _dir) = app().await;
        let (status, headers, body) = get(&app, "/admin/", None).await;
        assert_eq!(status, 200);
        assert_eq!(headers[header::CONTENT_TYPE], "text/html; charset=utf-8");
        let html = String::from_utf8(body).unwrap();
        assert!(
            html.contains("<script type=\"module\" src=\"app.js\">"),
            "{html}"
        );
        let (status, headers, _) = get(&app, "/admin", None).await;
        assert_eq!(status, 308);
        assert_eq!(headers[header::LOCATION], "/admin/");
        let mut js = 0;
        for file in ASSETS.files() {
            let name = file.path().to_str().unwrap();
            assert!(!name.contains('/'), "assets stay flat: {name}");
            let (status, headers, body) = get(&app, &format!("/admin/{name}"), None).await;
            assert_eq!(status, 200, "{name}");
            assert_ne!(
                headers[header::CONTENT_TYPE],
                "application/octet-stream",
                "{name}"
            );
            assert_eq!(body, file.contents(), "{name}");
            if name.ends_with(".js") {
                js += 1;
                // No inline handlers or eval: the CSP would block them.
                let text = std::str::from_utf8(file.contents()).unwrap();
                assert!(!text.contains("eval("), "{name}");
                assert!(
                    !text.contains("innerHTML"),
                    "{name}: builds DOM nodes, not HTML text"
                );
            }
        }
        assert!(js >= 13, "{js} modules");
        // Every module a module imports (`from './x.js'`) is embedded, so a page added to
        // the shell but not to the folder fails here, not in a browser.
        for file in ASSETS.files() {
            let name = file.path().to_str().unwrap();
            if !name.ends_with(".js") {
                continue;
            }
            let text = std::str::from_utf8(file.contents()).unwrap();
            for import in text.split("from './").skip(1) {
                let target = import.split('\'').next().unwrap();
                assert!(
                    ASSETS.get_file(target).is_some(),
                    "{name} imports {target}, which is not embedded"
                );
            }
        }
        let shell = std::str::from_utf8(ASSETS.get_file("app.js").unwrap().contents()).unwrap();
        for page in ["clients.js", "audit.js", "calibrations.js", "sessions.js"] {
            assert!(
                shell.contains(&format!("from './{page}'")),
                "app.js lacks {page}"
            );
        }
        let (status, _, body) = get(&app, "/admin/nope.js", None).await;
        assert_eq!(status, 404);
        assert!(String::from_utf8_lossy(&body).contains("not_found"));
        let (status, _, body) = get(&app, "/admin/?x=1", None).await;
        assert_eq!(status, 400, "{}", String::from_utf8_lossy(&body));
    }

    #[tokio::test]
    async fn bundled_recordings_are_listed_and_served_whole() {
        let (app, _dir) = app().await;
        let (status, _, body) = get(&app, "/admin/recordings", None).await;
        assert_eq!(status, 200);
        let v: serde_json::Value = serde_json::from_slice(&body).unwrap();
        let list = v["recordings"].as_array().unwrap();
        let on_disk: Vec<String> =
            std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/profiles"))
                .unwrap()
                .map(|e| e.unwrap().file_name().into_string().unwrap())
                .filter(|n| n.ends_with(RECORDING_SUFFIX))
                .collect();
        assert!(!on_disk.is_empty());
        assert_eq!(list.len(), on_disk.len());
        for entry in list {
            let file = entry["file"].as_str().unwrap();
            let (status, headers, body) =
                get(&app, &format!("/admin/recordings/{file}"), None).await;
            assert_eq!(status, 200, "{file}");
            assert_eq!(headers[header::CONTENT_TYPE], "application/json");
            assert_eq!(entry["bytes"].as_u64().unwrap() as usize, body.len());
            let disk =
                std::fs::read(format!("{}/profiles/{file}", env!("CARGO_MANIFEST_DIR"))).unwrap();
            assert!(body == disk, "{file} differs from the file");
            let rec: crate::estimation::Recording = serde_json::from_slice(&body).unwrap();
            assert_eq!(entry["name"], file.trim_end_matches(RECORDING_SUFFIX));
            rec.validate().unwrap();
        }
        // Profiles and the README of that folder are not recordings.
        let (status, _, _) = get(&app, "/admin/recordings/README.md", None).await;
        assert_eq!(status, 404);
    }

    #[tokio::test]
    async fn the_docs_page_lists_every_operation() {
        let (app, _dir) = app().await;
        let (status, _, body) = get(&app, "/docs", None).await;
        assert_eq!(status, 200);
        let html = String::from_utf8(body).unwrap();
        for (method, path) in crate::app::route_list() {
            let row = format!(
                "<td class=\"method\">{}</td><td class=\"path\"><code>{}</code>",
                method,
                docs::escape(path)
            );
            assert!(html.contains(&row), "{method} {path} missing from /docs");
        }
    }
}
