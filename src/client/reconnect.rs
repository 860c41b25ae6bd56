//! Reopening a stream that dropped (`--reconnect` of `handfit replay` and `handfit load`):
//! which failures are worth another try, how often to try, and the record of each drop
//! (frames lost in flight, how long the answers stopped) with its summary.
//!
//! A drop loses the frames sent on the old session and not yet answered: the server may
//! or may not have estimated them, and their answers cannot come on another session.
//! The tools do not send them again; the next session goes on from the next frame.
use super::{ClientError, ClientStream, Endpoint};
use serde::Serialize;
use std::time::{Duration, SystemTime, UNIX_EPOCH};
use tokio::time::Instant;
use tokio_tungstenite::tungstenite;

/// One connection attempt may take this long before it counts as failed (a balancer
/// or replica that accepts the TCP connection and never answers the upgrade).
pub const ATTEMPT_TIMEOUT: Duration = Duration::from_secs(3);

/// Waits between attempts: none before the first, then 50 ms doubling up to 1 s, so a
/// balancer that needs a moment to take a dead replica out is not hammered.
#[derive(Debug, Clone)]
pub struct Backoff {
    next: Duration,
}

impl Backoff {
    const FIRST: Duration = Duration::from_millis(50);
    const MAX: Duration = Duration::from_secs(1);

    pub fn new() -> Backoff {
        Backoff {
            next: Duration::ZERO,
        }
    }

    /// The wait before the next attempt.
    pub fn next_wait(&mut self) -> Duration {
        let wait = self.next;
        self.next = if wait.is_zero() {
            Self::FIRST
        } else {
            (wait * 2).min(Self::MAX)
        };
        wait
    }

    /// The wait [`Backoff::next_wait`] will give next.
    pub fn peek(&self) -> Duration {
        self.next
    }
}

impl Default for Backoff {
    fn default() -> Self {
        Self::new()
    }
}

/// True when opening the stream may work on another try: the connection failed or
/// timed out, or the server answered 5xx (no replica up, too many sessions, shutting
/// down), 408 or 429. Any other answer (401, 403, 404: no such calibration) will not
/// change by trying again.
pub fn worth_retrying(e: &ClientError) -> bool {
    match e {
        ClientError::Refused { status: s, .. } => *s >= 500 || *s == 408 || *s == 429,
        ClientError::Connect { source, .. } => !matches!(
            source.as_ref(),
            tungstenite::Error::Url(_) | tungstenite::Error::HttpFormat(_)
        ),
        _ => false,
    }
}

/// Opens a new session on `calibration`, trying until `deadline`; returns it with the
/// number of attempts it took. Fails at once on an answer that will not change.
pub async fn reopen(
    endpoint: &Endpoint,
    calibration: &str,
    deadline: Instant,
) -> Result<(ClientStream, u32), ClientError> {
    let mut backoff = Backoff::new();
    let mut attempts = 0;
    loop {
        let wait = backoff.next_wait();
        tokio::time::sleep(wait).await;
        attempts += 1;
        let limit = ATTEMPT_TIMEOUT.min(deadline.saturating_duration_since(Instant::now()));
        let result = match tokio::time::timeout(limit, endpoint.connect(calibration)).await {
            Ok(r) => r,
            Err(_) => Err(ClientError::Connect {
                url: endpoint.stream_url(calibration),
                source: Box::new(tungstenite::Error::Io(std::io::Error::new(
                    std::io::ErrorKind::TimedOut,
                    format!("no answer to the upgrade in {} ms", limit.as_millis()),
                ))),
            }),
        };
        match result {
            Ok(ws) => return Ok((ws, attempts)),
            Err(e) if !worth_retrying(&e) => return Err(e),
            // No next attempt fits before the deadline: say how many were made and why
            // the last one failed.
            Err(e) if Instant::now() + backoff.peek() >= deadline => {
                return Err(ClientError::Other(format!(
                    "no new session could be opened in {attempts} attempts before the deadline (the last: {e})"
                )));
            }
            Err(_) => continue,
        }
    }
}

/// Milliseconds since the Unix epoch, so that drops can be lined up with events seen
/// elsewhere (a replica killed at a known time).
pub fn unix_ms() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64() * 1000.0)
}

/// One drop of a session and what followed it.
#[derive(Debug, Clone, Serialize)]
pub struct Interruption {
    /// The session (its index in the run).
    pub session: usize,
    /// What ended the old session, as the tool saw it.
    pub cause: String,
    /// When the drop was seen, seconds since the run started and Unix milliseconds.
    pub at_s: f64,
    pub at_unix_ms: f64,
    /// Frames sent on the old session and never answered.
    pub lost_in_flight: u64,
    /// Their sequence numbers, first and last (they are consecutive).
    pub lost_seq: Option<[u64; 2]>,
    /// Attempts until a new session opened (0: none was needed, the run had ended).
    pub attempts: u32,
    /// From the drop to the new session's upgrade, ms; `None` without a new session.
    pub reopen_ms: Option<f64>,
    /// From the last answer on the old session to the first on the new one, ms: how
    /// long the answers stopped. `None` until (or unless) an answer came.
    pub gap_ms: Option<f64>,
    /// Frames not sent while no session was open (a paced sender skips them, as a
    /// glove's frames are stale by then).
    pub not_sent: u64,
    /// Why no new session was opened, when it was not.
    pub failed: Option<String>,
}

impl Interruption {
    /// A drop seen now, with the frames `first_lost..next_seq` unanswered.
    pub fn new(
        session: usize,
        cause: String,
        run_start: Instant,
        first_lost: u64,
        next_seq: u64,
    ) -> Interruption {
        let lost = next_seq.saturating_sub(first_lost);
        Interruption {
            session,
            cause,
            at_s: run_start.elapsed().as_secs_f64(),
            at_unix_ms: unix_ms(),
            lost_in_flight: lost,
            lost_seq: (lost > 0).then(|| [first_lost, next_seq - 1]),
            attempts: 0,
            reopen_ms: None,
            gap_ms: None,
            not_sent: 0,
            failed: None,
        }
    }

    /// One line for people.
    pub fn describe(&self) -> String {
        let lost = match self.lost_seq {
            Some([a, b]) if a == b => format!("1 frame lost in flight (seq {a})"),
            Some([a, b]) => format!(
                "{} frames lost in flight (seq {a}..{b})",
                self.lost_in_flight
            ),
            None => "no frame lost in flight".to_string(),
        };
        let after = match (&self.failed, self.reopen_ms, self.gap_ms) {
            (Some(why), _, _) => format!("not reopened: {why}"),
            (None, None, _) => "not reopened (nothing left to send)".to_string(),
            (None, Some(r), Some(g)) => format!(
                "reopened in {r:.0} ms after {} attempt(s), answers stopped for {g:.0} ms",
                self.attempts
            ),
            (None, Some(r), None) => format!(
                "reopened in {r:.0} ms after {} attempt(s), no answer since",
                self.attempts
            ),
        };
        let skipped = if self.not_sent > 0 {
            format!(", {} frames not sent meanwhile", self.not_sent)
        } else {
            String::new()
        };
        format!(
            "session {} dropped at {:.3} s ({}): {lost}; {after}{skipped}",
            self.session, self.at_s, self.cause
        )
    }
}

/// The drops of a run, summed up.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Summary {
    pub drops: usize,
    /// Sessions that dropped at least once.
    pub sessions: usize,
    pub reopened: usize,
    /// Drops after which no session could be opened although frames were left to send.
    pub not_reopened: usize,
    pub lost_in_flight: u64,
    pub not_sent: u64,
    pub gap_ms_median: Option<f64>,
    pub gap_ms_max: Option<f64>,
    pub reopen_ms_median: Option<f64>,
    pub reopen_ms_max: Option<f64>,
}

impl Summary {
    pub fn of(all: &[Interruption]) -> Summary {
        let mut sessions: Vec<usize> = all.iter().map(|i| i.session).collect();
        sessions.sort_unstable();
        sessions.dedup();
        let gaps: Vec<f64> = all.iter().filter_map(|i| i.gap_ms).collect();
        let reopens: Vec<f64> = all.iter().filter_map(|i| i.reopen_ms).collect();
        Summary {
            drops: all.len(),
            sessions: sessions.len(),
            reopened: reopens.len(),
            not_reopened: all.iter().filter(|i| i.failed.is_some()).count(),
            lost_in_flight: all.iter().map(|i| i.lost_in_flight).sum(),
            not_sent: all.iter().map(|i| i.not_sent).sum(),
            gap_ms_median: median(&gaps),
            gap_ms_max: gaps.iter().copied().reduce(f64::max),
            reopen_ms_median: median(&reopens),
            reopen_ms_max: reopens.iter().copied().reduce(f64::max),
        }
    }

    /// One line for people.
    pub fn describe(&self) -> String {
        let ms = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.0}"));
        format!(
            "reconnects: {} drops in {} sessions, {} reopened, {} not; {} frames lost in flight, \
             {} not sent while reconnecting; answers stopped for median {} ms, max {} ms; \
             reopen median {} ms, max {} ms",
            self.drops,
            self.sessions,
            self.reopened,
            self.not_reopened,
            self.lost_in_flight,
            self.not_sent,
            ms(self.gap_ms_median),
            ms(self.gap_ms_max),
            ms(self.reopen_ms_median),
            ms(self.reopen_ms_max),
        )
    }
}

fn median(v: &[f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    Some(if n % 2 == 1 {
        s[n / 2]
    } else {
        (s[n / 2 - 1] + s[n / 2]) / 2.0
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn http_refusal(status: u16) -> ClientError {
        ClientError::Refused {
            url: "ws://h/x".into(),
            status,
            problem: "refused".into(),
        }
    }

    #[test]
    fn backoff_starts_at_once_then_doubles_to_a_second() {
        let mut b = Backoff::new();
        let waits: Vec<u128> = (0..8).map(|_| b.next_wait().as_millis()).collect();
        assert_eq!(waits, [0, 50, 100, 200, 400, 800, 1000, 1000]);
    }

    #[test]
    fn only_passing_failures_are_retried() {
        for s in [500, 502, 503, 408, 429] {
            assert!(worth_retrying(&http_refusal(s)), "{s}");
        }
        for s in [400, 401, 403, 404] {
            assert!(!worth_retrying(&http_refusal(s)), "{s}");
        }
        let refused = ClientError::Connect {
            url: "ws://h/x".into(),
            source: Box::new(tungstenite::Error::Io(std::io::Error::from(
                std::io::ErrorKind::ConnectionRefused,
            ))),
        };
        assert!(worth_retrying(&refused));
        assert!(!worth_retrying(&ClientError::BadUrl("x".into())));
    }

    #[tokio::test]
    async fn reopen_gives_up_at_the_deadline_on_a_closed_port() {
        // A port nothing listens on: bound, then released.
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let e = Endpoint::parse(&format!("http://127.0.0.1:{port}"), None).unwrap();
        let t0 = Instant::now();
        let err = reopen(&e, "c", t0 + Duration::from_millis(400))
            .await
            .expect_err("nothing listens there");
        let took = t0.elapsed();
        // How many attempts fit depends on the machine's speed (at most 4: waits of 0,
        // 50, 100 and 200 ms); the answer says how many, and why the last failed.
        let text = err.to_string();
        assert!(text.contains("attempts before the deadline"), "{text}");
        assert!(text.contains("(the last: cannot open the stream"), "{text}");
        // Given up by the deadline, not after an attempt's own time limit.
        assert!(took < ATTEMPT_TIMEOUT, "{took:?}");
    }

    #[test]
    fn an_interruption_counts_the_frames_in_flight() {
        let start = Instant::now();
        let i = Interruption::new(3, "connection ended".into(), start, 40, 43);
        assert_eq!(i.lost_in_flight, 3);
        assert_eq!(i.lost_seq, Some([40, 42]));
        assert!(
            i.describe()
                .contains("3 frames lost in flight (seq 40..42)")
        );
        let none = Interruption::new(3, "x".into(), start, 43, 43);
        assert_eq!((none.lost_in_flight, none.lost_seq), (0, None));
        assert!(none.describe().contains("no frame lost"));
    }

    #[test]
    fn the_summary_adds_up() {
        let start = Instant::now();
        let mut a = Interruption::new(0, "x".into(), start, 10, 12);
        a.reopen_ms = Some(100.0);
        a.gap_ms = Some(150.0);
        a.not_sent = 4;
        let mut b = Interruption::new(0, "x".into(), start, 30, 31);
        b.reopen_ms = Some(300.0);
        b.gap_ms = Some(350.0);
        let mut c = Interruption::new(2, "x".into(), start, 5, 5);
        c.failed = Some("404".into());
        let s = Summary::of(&[a, b, c]);
        assert_eq!(
            s,
            Summary {
                drops: 3,
                sessions: 2,
                reopened: 2,
                not_reopened: 1,
                lost_in_flight: 3,
                not_sent: 4,
                gap_ms_median: Some(250.0),
                gap_ms_max: Some(350.0),
                reopen_ms_median: Some(200.0),
                reopen_ms_max: Some(300.0),
            }
        );
        assert_eq!(Summary::of(&[]).gap_ms_median, None);
    }
}
