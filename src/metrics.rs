//! Prometheus metrics: sessions open, frames estimated, estimate latency, errors by code,
//! and the process's resident memory (read at scrape time, so the load tool can work
//! out memory per session).
use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{Histogram, exponential_buckets};
use prometheus_client::registry::Registry;

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct ErrorLabels {
    code: String,
}

pub struct Metrics {
    registry: Registry,
    sessions_open: Gauge,
    sessions_total: Counter,
    frames_estimated: Counter,
    estimate_latency: Histogram,
    errors: Family<ErrorLabels, Counter>,
    resident_memory: Gauge,
}

impl Default for Metrics {
    fn default() -> Self {
        Metrics::new()
    }
}

impl Metrics {
    pub fn new() -> Metrics {
        let mut registry = Registry::default();
        let sessions_open = Gauge::default();
        let sessions_total = Counter::default();
        let frames_estimated = Counter::default();
        // 1 µs to about 0.5 s: one frame's estimate takes microseconds.
        let estimate_latency = Histogram::new(exponential_buckets(1e-6, 2.0, 20));
        let errors = Family::<ErrorLabels, Counter>::default();
        let resident_memory = Gauge::default();
        registry.register(
            "handfit_sessions_open",
            "WebSocket sessions open now",
            sessions_open.clone(),
        );
        registry.register(
            "handfit_sessions",
            "WebSocket sessions opened since start",
            sessions_total.clone(),
        );
        registry.register(
            "handfit_frames_estimated",
            "Frames turned into joint angles",
            frames_estimated.clone(),
        );
        registry.register(
            "handfit_estimate_latency_seconds",
            "Time to estimate one frame",
            estimate_latency.clone(),
        );
        registry.register(
            "handfit_errors",
            "Errors answered, by stable code",
            errors.clone(),
        );
        registry.register(
            "process_resident_memory_bytes",
            "Resident memory of this process",
            resident_memory.clone(),
        );
        Metrics {
            registry,
            sessions_open,
            sessions_total,
            frames_estimated,
            estimate_latency,
            errors,
            resident_memory,
        }
    }

    pub fn session_opened(&self) {
        self.sessions_open.inc();
        self.sessions_total.inc();
    }

    pub fn session_closed(&self) {
        self.sessions_open.dec();
    }

    /// One frame estimated, with the time the estimation took.
    pub fn frame_estimated(&self, latency: std::time::Duration) {
        self.frames_estimated.inc();
        self.estimate_latency.observe(latency.as_secs_f64());
    }

    /// One error answered, by its stable code (`invalid_input`, ...).
    pub fn error(&self, code: &str) {
        self.errors
            .get_or_create(&ErrorLabels {
                code: code.to_string(),
            })
            .inc();
    }

    /// The text exposition format, with resident memory read now.
    pub fn encode(&self) -> String {
        if let Some(bytes) = resident_memory_bytes() {
            self.resident_memory
                .set(i64::try_from(bytes).unwrap_or(i64::MAX));
        }
        let mut out = String::new();
        // Writing into a String cannot fail.
        let _ = prometheus_client::encoding::text::encode(&mut out, &self.registry);
        out
    }
}

/// `VmRSS` of `/proc/self/status` (Linux); `None` elsewhere.
pub fn resident_memory_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kib: u64 = line
        .trim_start_matches("VmRSS:")
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    Some(kib * 1024)
}
