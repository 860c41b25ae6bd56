//! Streaming sessions as an admin sees them: the live ones and the recently finished.
use super::Admin;
use super::error::ApiError;
use super::extract::{JsonResponse, Query};
use crate::state::AppState;
use axum::extract::State;
use serde::Deserialize;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionsQuery {
    limit: Option<usize>,
}

pub async fn list(
    State(state): State<AppState>,
    _: Admin,
    Query(q): Query<SessionsQuery>,
) -> Result<JsonResponse, ApiError> {
    let (live, recent) = state.service.list_sessions(q.limit).await?;
    Ok(JsonResponse::ok(&serde_json::json!({
        "live": live,
        "recent": recent,
    })))
}
