//! Operations routes: liveness, readiness (the database answers and takes writes) and
//! metrics.
use super::error::ApiError;
use super::extract::JsonResponse;
use crate::service::ServiceError;
use crate::state::AppState;
use axum::extract::State;
use axum::http::header;
use axum::response::IntoResponse;

pub async fn healthz() -> JsonResponse {
    JsonResponse::ok(&serde_json::json!({"status": "ok"}))
}

/// Ready when the database answers and writes can succeed (see
/// [`crate::store::Store::readiness`]); otherwise 503 with `Retry-After`, so a load
/// balancer sends this server no traffic until the database takes writes again.
pub async fn readyz(State(state): State<AppState>) -> Result<JsonResponse, ApiError> {
    match state.service.store.readiness().await {
        Ok(()) => Ok(JsonResponse::ok(&serde_json::json!({"status": "ready"}))),
        Err(e) => {
            tracing::warn!(error = %crate::error_chain::chain(&e), "readiness check: the database cannot take writes now");
            let kind = e
                .unavailable_kind()
                .unwrap_or(crate::store::Unavailable::Storage);
            Err(ServiceError::Unavailable(format!("not ready: {}", kind.detail())).into())
        }
    }
}

pub async fn metrics(State(state): State<AppState>) -> impl IntoResponse {
    let recorder = state.service.recorder.counts();
    let load = |c: &std::sync::atomic::AtomicU64| c.load(std::sync::atomic::Ordering::Relaxed);
    let now = crate::metrics::Snapshot {
        records_written: load(&recorder.written),
        records_retried: load(&recorder.retried),
        records_dropped: load(&recorder.dropped),
        records_discarded: load(&recorder.discarded),
        records_unwritten_at_stop: load(&recorder.unwritten_at_stop),
        records_pending: state.service.recorder.pending() as u64,
        body_bytes_held: state.bodies.held() as u64,
    };
    (
        [(
            header::CONTENT_TYPE,
            "application/openmetrics-text; version=1.0.0; charset=utf-8",
        )],
        state.metrics.encode(&now),
    )
}
