//! Operations routes: liveness, readiness (the database answers) and metrics.
use super::error::ApiError;
use super::extract::JsonResponse;
use crate::app::AppState;
use axum::extract::State;
use axum::http::header;
use axum::response::IntoResponse;

pub async fn healthz() -> JsonResponse {
    JsonResponse::ok(&serde_json::json!({"status": "ok"}))
}

pub async fn readyz(State(state): State<AppState>) -> Result<JsonResponse, ApiError> {
    match state.store.ping().await {
        Ok(()) => Ok(JsonResponse::ok(&serde_json::json!({"status": "ready"}))),
        Err(e) => {
            tracing::warn!(error = %e, "readiness check: database not reachable");
            Err(ApiError::unavailable("the database is not reachable"))
        }
    }
}

pub async fn metrics(State(state): State<AppState>) -> impl IntoResponse {
    (
        [(
            header::CONTENT_TYPE,
            "application/openmetrics-text; version=1.0.0; charset=utf-8",
        )],
        state.metrics.encode(),
    )
}
