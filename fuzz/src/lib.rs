//! What the fuzz targets share: one server state per process (a scratch SQLite
//! database with the bundled base persons and one calibration), its router, and a
//! request sent through it, as a client's request would go.
use axum::body::Body;
use axum::http::{Request, header};
use std::sync::{Arc, OnceLock};
use tower::ServiceExt;

pub const ADMIN: &str = "fuzz-admin-token";

pub struct App {
    pub runtime: tokio::runtime::Runtime,
    pub state: handfit::state::AppState,
    pub router: axum::Router,
    /// A calibration made from the bundled base persons, for the session target.
    pub calibration: Arc<handfit::service::calibrations::PreparedCalibration>,
}

/// The process's server, made on first use.
pub fn app() -> &'static App {
    static APP: OnceLock<App> = OnceLock::new();
    APP.get_or_init(|| {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("runtime");
        let dir = scratch_dir();
        std::fs::create_dir_all(&dir).expect("scratch folder");
        let url = format!("sqlite://{}", dir.join("fuzz.db").display());
        let mut config = handfit::config::Config::new("127.0.0.1:0".parse().unwrap(), url, ADMIN);
        // Every input is a request of one client: with the per-client limits on, all
        // but the first 30 would be answered 429 before their bodies are read.
        config.fit_limit = handfit::config::RateLimit::OFF;
        config.estimate_limit = handfit::config::RateLimit::OFF;
        let state = runtime
            .block_on(handfit::state::AppState::open(config))
            .expect("state");
        let router = handfit::app::router(state.clone());
        let req = Request::post("/v1/calibrations")
            .header(header::CONTENT_TYPE, "application/json")
            .body(Body::from(
                r#"{"user": "fuzz", "fist": [[140.0, 145.0, 150.0, 155.0, 160.0]]}"#,
            ))
            .expect("request");
        let calibration = runtime.block_on(async {
            let res = router.clone().oneshot(req).await.expect("infallible");
            assert_eq!(
                res.status(),
                201,
                "a calibration from the bundled base persons"
            );
            let body = axum::body::to_bytes(res.into_body(), usize::MAX)
                .await
                .expect("body");
            let v: serde_json::Value = serde_json::from_slice(&body).expect("JSON");
            let id = v["id"].as_str().expect("id");
            // Made without a token (the open mode): the anonymous client's to open.
            let anonymous = handfit::service::auth::Principal::anonymous();
            state
                .service
                .prepared(&anonymous, id)
                .await
                .expect("prepared")
        });
        App {
            runtime,
            state,
            router,
            calibration,
        }
    })
}

/// A scratch folder for this process's database. libFuzzer ends the process without
/// running destructors, so folders left by earlier runs whose process is gone are
/// removed here.
fn scratch_dir() -> std::path::PathBuf {
    let tmp = std::env::temp_dir();
    if let Ok(entries) = std::fs::read_dir(&tmp) {
        for e in entries.flatten() {
            let name = e.file_name();
            let Some(pid) = name.to_str().and_then(|n| n.strip_prefix("handfit-fuzz-")) else {
                continue;
            };
            if !std::path::Path::new("/proc").join(pid).exists() {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
    let dir = tmp.join(format!("handfit-fuzz-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Sends `body` as JSON to `POST path` with the admin token; the status and body.
pub fn post(path: &str, body: &[u8]) -> (u16, String, Vec<u8>) {
    let app = app();
    let req = Request::post(path)
        .header(header::AUTHORIZATION, format!("Bearer {ADMIN}"))
        .header(header::CONTENT_TYPE, "application/json")
        .body(Body::from(body.to_vec()))
        .expect("request");
    app.runtime.block_on(async {
        let res = app.router.clone().oneshot(req).await.expect("infallible");
        let status = res.status().as_u16();
        let content_type = res
            .headers()
            .get(header::CONTENT_TYPE)
            .and_then(|v| v.to_str().ok())
            .unwrap_or("")
            .to_string();
        let bytes = axum::body::to_bytes(res.into_body(), usize::MAX)
            .await
            .expect("response body");
        (status, content_type, bytes.to_vec())
    })
}

/// Panics (a finding) unless the answer is one `openapi.yaml` lists for the route and
/// an error is problem+json.
pub fn check_answer(route: &str, allowed: &[u16], answer: &(u16, String, Vec<u8>)) {
    let (status, content_type, body) = answer;
    let text = String::from_utf8_lossy(body);
    assert!(
        allowed.contains(status),
        "{route}: status {status} not in {allowed:?}: {text}"
    );
    if *status >= 400 {
        assert_eq!(content_type, "application/problem+json", "{route}: {text}");
        let v: serde_json::Value = serde_json::from_slice(body).expect("problem+json parses");
        assert_eq!(v["status"].as_u64(), Some(u64::from(*status)), "{text}");
    } else {
        let v: serde_json::Value = serde_json::from_slice(body).expect("JSON parses");
        assert!(!text.contains("null"), "{route}: a null in {text}");
        assert!(v.is_object());
    }
}
