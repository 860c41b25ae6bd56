//! Prepared models by calibration id: each calibration's `Model` (covariances
//! factorized) is built once and shared by every session and request that uses it.
use super::{LoadedCalibration, Store, StoreError};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use tokio::sync::OnceCell;

/// Calibrations kept prepared; the least recently used one goes first past this.
pub const DEFAULT_CAPACITY: usize = 1024;

type Cell = Arc<OnceCell<Arc<LoadedCalibration>>>;

struct Entry {
    cell: Cell,
    last_used: u64,
}

struct Inner {
    capacity: usize,
    tick: u64,
    entries: HashMap<String, Entry>,
}

/// Bounded; sessions hold their own `Arc`, so eviction never disturbs a live one.
#[derive(Clone)]
pub struct ModelCache {
    inner: Arc<Mutex<Inner>>,
}

impl Default for ModelCache {
    fn default() -> Self {
        ModelCache::new(DEFAULT_CAPACITY)
    }
}

enum LoadFailure {
    NotFound,
    Store(StoreError),
}

impl ModelCache {
    pub fn new(capacity: usize) -> ModelCache {
        ModelCache {
            inner: Arc::new(Mutex::new(Inner {
                capacity: capacity.max(1),
                tick: 0,
                entries: HashMap::new(),
            })),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        // A panic while holding this lock leaves the map consistent (every update is
        // one insert or remove), so a poisoned lock is still usable.
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn cell(&self, id: &str) -> Cell {
        let mut inner = self.lock();
        inner.tick += 1;
        let tick = inner.tick;
        if let Some(e) = inner.entries.get_mut(id) {
            e.last_used = tick;
            return e.cell.clone();
        }
        if inner.entries.len() >= inner.capacity {
            let oldest = inner
                .entries
                .iter()
                .min_by_key(|(_, e)| e.last_used)
                .map(|(k, _)| k.clone());
            if let Some(k) = oldest {
                inner.entries.remove(&k);
            }
        }
        let cell = Cell::default();
        inner.entries.insert(
            id.to_string(),
            Entry {
                cell: cell.clone(),
                last_used: tick,
            },
        );
        cell
    }

    fn forget(&self, id: &str, cell: &Cell) {
        let mut inner = self.lock();
        if inner
            .entries
            .get(id)
            .is_some_and(|e| Arc::ptr_eq(&e.cell, cell))
        {
            inner.entries.remove(id);
        }
    }

    /// The prepared calibration, loading it on first use; `None` for an unknown id.
    pub async fn get(
        &self,
        store: &Store,
        id: &str,
    ) -> Result<Option<Arc<LoadedCalibration>>, StoreError> {
        let cell = self.cell(id);
        let loaded = cell
            .get_or_try_init(|| async {
                match store.load_calibration(id).await {
                    Ok(Some(c)) => Ok(Arc::new(c)),
                    Ok(None) => Err(LoadFailure::NotFound),
                    Err(e) => Err(LoadFailure::Store(e)),
                }
            })
            .await;
        match loaded {
            Ok(c) => Ok(Some(c.clone())),
            Err(failure) => {
                self.forget(id, &cell);
                match failure {
                    LoadFailure::NotFound => Ok(None),
                    LoadFailure::Store(e) => Err(e),
                }
            }
        }
    }

    /// Drops a calibration (deleted); sessions already holding it keep theirs.
    pub fn invalidate(&self, id: &str) {
        self.lock().entries.remove(id);
    }

    /// Calibrations currently prepared.
    pub fn len(&self) -> usize {
        self.lock().entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}
