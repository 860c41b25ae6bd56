//! The calibration service: every domain rule of the server, below the transports.
//! REST ([`crate::http`]) and streaming ([`crate::ws`]) both call it and never each
//! other; it owns input checks ([`input`]), who may do what ([`auth`]), base persons
//! and the hand-size model ([`base_persons`]), calibrations and their prepared models
//! ([`calibrations`]), enrollment of a user's own trials ([`enrollment`]), live sessions and their records ([`sessions`]), stream tickets
//! ([`tickets`]), rate limits per client and per stream ([`limits`]) and the bundled
//! profiles ([`bundled`]). Its one error type,
//! [`ServiceError`], becomes what a client sees in one place ([`ServiceError::problem`]).
pub mod audit;
pub mod auth;
pub mod base_persons;
pub mod bundled;
pub mod calibrations;
pub mod clients;
pub mod enrollment;
pub mod error;
pub mod idempotency;
pub mod input;
pub mod limits;
pub mod output;
pub mod sessions;
pub mod tickets;

pub use error::ServiceError;

use crate::config::Config;
use crate::metrics::Metrics;
use crate::store::Store;
use std::sync::{Arc, Mutex};

/// The service's state; cheap to clone (everything is shared).
#[derive(Clone)]
pub struct Service {
    pub store: Store,
    pub metrics: Arc<Metrics>,
    pub access: auth::Access,
    pub tickets: tickets::Tickets,
    pub sessions: sessions::Sessions,
    pub recorder: sessions::Recorder,
    pub limits: limits::Limits,
    /// How long answers of writes sent with an `Idempotency-Key` are kept.
    pub idempotency_ttl: std::time::Duration,
    /// Prepared calibrations by id and revision: a calibration changed in place (an
    /// enrollment, on any server) has a new revision, so its next use prepares it anew.
    models: Arc<quick_cache::sync::Cache<(String, i64), Arc<calibrations::PreparedCalibration>>>,
    bases: Arc<Mutex<Option<Arc<base_persons::BaseSet>>>>,
}

impl Service {
    /// The service over an open store. Starts the session recorder and the rate limits'
    /// sweeper on the current runtime.
    pub fn new(config: &Config, store: Store, metrics: Arc<Metrics>) -> Service {
        Service {
            access: auth::Access::new(
                &config.admin_token,
                // Checked when the configuration was validated.
                &auth::configured_clients(&config.client_tokens).unwrap_or_default(),
                store.clone(),
            ),
            tickets: tickets::Tickets::new(&config.admin_token),
            sessions: sessions::Sessions::new(config.max_sessions),
            recorder: sessions::Recorder::start(store.clone()),
            limits: limits::Limits::start(config),
            idempotency_ttl: config.idempotency_ttl,
            models: Arc::new(quick_cache::sync::Cache::new(
                calibrations::MODEL_CACHE_CAPACITY,
            )),
            bases: Arc::default(),
            store,
            metrics,
        }
    }
}

/// Refuses to go on with a value that holds a number that is not finite: serde writes
/// NaN and infinities as `null`, and nothing stored or sent may hold one.
pub fn check_finite<T: serde::Serialize>(what: &str, value: &T) -> Result<(), ServiceError> {
    let v = serde_json::to_value(value).map_err(|e| ServiceError::internal("serializing", e))?;
    match find_null(&v, &mut String::from("$")) {
        None => Ok(()),
        Some(path) => Err(ServiceError::internal(
            "non-finite number",
            NotFinite(format!("{what}: {path} is not a finite number")),
        )),
    }
}

#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct NotFinite(String);

/// The path of the first `null` in `v`, if any.
pub fn find_null(v: &serde_json::Value, path: &mut String) -> Option<String> {
    match v {
        serde_json::Value::Null => Some(path.clone()),
        serde_json::Value::Array(items) => items.iter().enumerate().find_map(|(i, x)| {
            let len = path.len();
            path.push_str(&format!("[{i}]"));
            let found = find_null(x, path);
            path.truncate(len);
            found
        }),
        serde_json::Value::Object(map) => map.iter().find_map(|(k, x)| {
            let len = path.len();
            path.push('.');
            path.push_str(k);
            let found = find_null(x, path);
            path.truncate(len);
            found
        }),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nulls_are_found_with_their_path() {
        let v = serde_json::json!({"a": [1, {"b": null}], "c": 2});
        assert_eq!(find_null(&v, &mut "$".into()), Some("$.a[1].b".into()));
        assert!(check_finite("x", &vec![1.0, f64::NAN]).is_err());
        assert!(check_finite("x", &vec![1.0, 2.0]).is_ok());
    }
}
