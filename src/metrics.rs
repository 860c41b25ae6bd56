//! Prometheus metrics: sessions open, frames estimated, estimate latency, errors by code,
//! the session recorder's work (records written, retried, dropped, waiting), the bytes
//! of request bodies held, reloads of the TLS certificate, and the process's resident
//! memory. The last three are read
//! at scrape time ([`Snapshot`]); memory so the load tool can work out memory per
//! session.
use crate::problem::ProblemCode;
use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{Histogram, exponential_buckets};
use prometheus_client::registry::Registry;

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct ErrorLabels {
    code: ProblemCode,
}

/// A code as a label value: its wire name.
impl prometheus_client::encoding::EncodeLabelValue for ProblemCode {
    fn encode(
        &self,
        encoder: &mut prometheus_client::encoding::LabelValueEncoder<'_>,
    ) -> Result<(), std::fmt::Error> {
        std::fmt::Write::write_str(encoder, self.as_str())
    }
}

/// What made the server load its TLS certificate again.
#[derive(Clone, Copy, Debug, Hash, PartialEq, Eq)]
pub enum ReloadTrigger {
    /// SIGHUP.
    Signal,
    /// The certificate or key file changed.
    FileChange,
}

impl ReloadTrigger {
    pub fn as_str(self) -> &'static str {
        match self {
            ReloadTrigger::Signal => "sighup",
            ReloadTrigger::FileChange => "files",
        }
    }
}

impl prometheus_client::encoding::EncodeLabelValue for ReloadTrigger {
    fn encode(
        &self,
        encoder: &mut prometheus_client::encoding::LabelValueEncoder<'_>,
    ) -> Result<(), std::fmt::Error> {
        std::fmt::Write::write_str(encoder, self.as_str())
    }
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct ReloadLabels {
    trigger: ReloadTrigger,
}

pub struct Metrics {
    registry: Registry,
    sessions_open: Gauge,
    sessions_total: Counter,
    frames_estimated: Counter,
    estimate_latency: Histogram,
    errors: Family<ErrorLabels, Counter>,
    resident_memory: Gauge,
    records_written: Counter,
    records_retried: Counter,
    records_dropped: Counter,
    records_discarded: Counter,
    records_unwritten_at_stop: Counter,
    records_pending: Gauge,
    body_bytes_held: Gauge,
    tls_reloads: Family<ReloadLabels, Counter>,
    tls_reload_failures: Family<ReloadLabels, Counter>,
}

/// Values kept elsewhere (the session recorder, the body guard), read at scrape time.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Snapshot {
    pub records_written: u64,
    /// Writes that failed and were tried again.
    pub records_retried: u64,
    /// Found the recorder's queue full: lost, and counted here.
    pub records_dropped: u64,
    /// Not stored: their calibration was deleted or erased before the session ended.
    pub records_discarded: u64,
    /// Still unwritten when the server stopped.
    pub records_unwritten_at_stop: u64,
    /// Queued and not yet written.
    pub records_pending: u64,
    pub body_bytes_held: u64,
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
        let records_written = Counter::default();
        let records_retried = Counter::default();
        let records_dropped = Counter::default();
        let records_discarded = Counter::default();
        let records_unwritten_at_stop = Counter::default();
        let records_pending = Gauge::default();
        let body_bytes_held = Gauge::default();
        let tls_reloads = Family::<ReloadLabels, Counter>::default();
        let tls_reload_failures = Family::<ReloadLabels, Counter>::default();
        // Both triggers shown from the start, at 0.
        for trigger in [ReloadTrigger::Signal, ReloadTrigger::FileChange] {
            let _ = tls_reloads.get_or_create(&ReloadLabels { trigger });
            let _ = tls_reload_failures.get_or_create(&ReloadLabels { trigger });
        }
        registry.register(
            "handfit_tls_reloads",
            "TLS certificate reloads that took effect, by trigger (sighup, files)",
            tls_reloads.clone(),
        );
        registry.register(
            "handfit_tls_reload_failures",
            "TLS certificate reloads that failed, the certificate in use kept, by trigger",
            tls_reload_failures.clone(),
        );
        registry.register(
            "handfit_session_records_written",
            "Session records written to the database",
            records_written.clone(),
        );
        registry.register(
            "handfit_session_records_retried",
            "Session record writes that failed and were tried again",
            records_retried.clone(),
        );
        registry.register(
            "handfit_session_records_dropped",
            "Session records lost because the record queue was full",
            records_dropped.clone(),
        );
        registry.register(
            "handfit_session_records_discarded",
            "Session records not stored because their calibration was deleted or erased before the session ended",
            records_discarded.clone(),
        );
        registry.register(
            "handfit_session_records_unwritten_at_stop",
            "Session records still unwritten when the server stopped",
            records_unwritten_at_stop.clone(),
        );
        registry.register(
            "handfit_session_records_pending",
            "Session records queued and not yet written",
            records_pending.clone(),
        );
        registry.register(
            "handfit_request_body_bytes_held",
            "Bytes of request bodies held now, all requests together",
            body_bytes_held.clone(),
        );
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
            records_written,
            records_retried,
            records_dropped,
            records_discarded,
            records_unwritten_at_stop,
            records_pending,
            body_bytes_held,
            tls_reloads,
            tls_reload_failures,
        }
    }

    /// The TLS certificate and key were loaded again and are in use.
    pub fn tls_reloaded(&self, trigger: ReloadTrigger) {
        self.tls_reloads
            .get_or_create(&ReloadLabels { trigger })
            .inc();
    }

    /// A reload of the TLS certificate failed; the previous one is in use.
    pub fn tls_reload_failed(&self, trigger: ReloadTrigger) {
        self.tls_reload_failures
            .get_or_create(&ReloadLabels { trigger })
            .inc();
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
    pub fn error(&self, code: ProblemCode) {
        self.errors.get_or_create(&ErrorLabels { code }).inc();
    }

    /// The text exposition format, with `now` and resident memory read now.
    pub fn encode(&self, now: &Snapshot) -> String {
        use std::sync::atomic::Ordering;
        let gauge = |v: u64| i64::try_from(v).unwrap_or(i64::MAX);
        // Counted where the work is done; a counter here only shows that count.
        for (c, v) in [
            (&self.records_written, now.records_written),
            (&self.records_retried, now.records_retried),
            (&self.records_dropped, now.records_dropped),
            (&self.records_discarded, now.records_discarded),
            (
                &self.records_unwritten_at_stop,
                now.records_unwritten_at_stop,
            ),
        ] {
            c.inner().store(v, Ordering::Relaxed);
        }
        self.records_pending.set(gauge(now.records_pending));
        self.body_bytes_held.set(gauge(now.body_bytes_held));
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_kept_elsewhere_are_shown_as_read() {
        let m = Metrics::new();
        let now = Snapshot {
            records_written: 7,
            records_retried: 2,
            records_dropped: 1,
            records_discarded: 5,
            records_unwritten_at_stop: 0,
            records_pending: 3,
            body_bytes_held: 4096,
        };
        let text = m.encode(&now);
        for line in [
            "handfit_session_records_written_total 7",
            "handfit_session_records_retried_total 2",
            "handfit_session_records_dropped_total 1",
            "handfit_session_records_discarded_total 5",
            "handfit_session_records_unwritten_at_stop_total 0",
            "handfit_session_records_pending 3",
            "handfit_request_body_bytes_held 4096",
        ] {
            assert!(text.lines().any(|l| l == line), "{line} in\n{text}");
        }
        for line in [
            "handfit_tls_reloads_total{trigger=\"sighup\"} 0",
            "handfit_tls_reloads_total{trigger=\"files\"} 0",
            "handfit_tls_reload_failures_total{trigger=\"files\"} 0",
        ] {
            assert!(text.lines().any(|l| l == line), "{line} in\n{text}");
        }
        m.tls_reloaded(ReloadTrigger::Signal);
        m.tls_reload_failed(ReloadTrigger::FileChange);
        let text = m.encode(&now);
        for line in [
            "handfit_tls_reloads_total{trigger=\"sighup\"} 1",
            "handfit_tls_reloads_total{trigger=\"files\"} 0",
            "handfit_tls_reload_failures_total{trigger=\"files\"} 1",
        ] {
            assert!(text.lines().any(|l| l == line), "{line} in\n{text}");
        }
        let later = Snapshot {
            records_written: 9,
            ..now
        };
        assert!(
            m.encode(&later)
                .contains("handfit_session_records_written_total 9\n")
        );
    }
}
