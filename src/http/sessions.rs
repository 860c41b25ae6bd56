//! Streaming sessions as seen by an admin: the live ones and the recently finished.
use super::Admin;
use super::error::ApiError;
use super::extract::{JsonResponse, Query};
use crate::app::AppState;
use axum::extract::State;
use serde::{Deserialize, Serialize};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionsQuery {
    limit: Option<usize>,
}

pub const MAX_RECENT: usize = 1000;

#[derive(Serialize)]
struct FinishedOut {
    id: String,
    calibration_id: String,
    started_at: String,
    ended_at: String,
    frames: u64,
    errors: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    close_code: Option<u16>,
}

pub async fn list(
    State(state): State<AppState>,
    _: Admin,
    Query(q): Query<SessionsQuery>,
) -> Result<JsonResponse, ApiError> {
    let limit = q.limit.unwrap_or(100);
    if limit == 0 || limit > MAX_RECENT {
        return Err(ApiError::invalid_input(format!(
            "limit is {limit}; it must be 1 to {MAX_RECENT}"
        )));
    }
    let recent: Vec<FinishedOut> = state
        .store
        .recent_sessions(limit)
        .await?
        .into_iter()
        .map(|r| FinishedOut {
            id: r.id,
            calibration_id: r.calibration_id,
            started_at: r.started_at,
            ended_at: r.ended_at,
            frames: r.frames,
            errors: r.errors,
            close_code: r.close_code,
        })
        .collect();
    Ok(JsonResponse::ok(&serde_json::json!({
        "live": state.sessions.live(),
        "recent": recent,
    })))
}
