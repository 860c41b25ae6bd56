//! SQLite persistence: base persons, calibrations (each with its own generated model)
//! and finished sessions. WAL, `synchronous=FULL`, writes begun `IMMEDIATE`.
//! (Skeleton: the store work fills this in; the names below are the contract.)
use crate::estimation::{Model, Normalization};
use std::sync::Arc;

#[derive(Clone)]
pub struct Store {}

/// Prepared models by calibration id, loaded once and shared by sessions.
#[derive(Clone, Default)]
pub struct ModelCache {}

/// What a streaming session or the estimate route needs of a calibration.
pub struct LoadedCalibration {
    pub id: String,
    pub user: String,
    pub model: Model,
    /// `Some`: the client sends raw frames and they are normalized with this.
    pub normalization: Option<Normalization>,
}

/// One finished WebSocket session.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SessionRecord {
    pub id: String,
    pub calibration_id: String,
    /// RFC 3339.
    pub started_at: String,
    pub ended_at: String,
    pub frames: u64,
    pub errors: u64,
    pub close_code: Option<u16>,
}

#[derive(Debug)]
pub enum StoreError {}

impl ModelCache {
    pub async fn get(
        &self,
        _store: &Store,
        _id: &str,
    ) -> Result<Option<Arc<LoadedCalibration>>, StoreError> {
        unimplemented!()
    }
}

impl Store {
    pub async fn record_session(&self, _rec: &SessionRecord) -> Result<(), StoreError> {
        unimplemented!()
    }
}
