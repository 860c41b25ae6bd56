//! Rate limits: how much of the expensive work one client may ask for, and how fast one
//! stream may send. The rule and its state live here; the transports call it (REST
//! before each model fit and each estimate batch, the socket loop for each message).
//!
//! - Model fits (creating a calibration, enrolling trials into one, uploading or
//!   replacing a base person) and frames estimated over REST are limited per client:
//!   a burst, then a steady rate (`--fit-rate`/`--fit-burst`,
//!   `--estimate-rate`/`--estimate-burst`; the defaults and why they are what they
//!   are: `crate::config::defaults`). Past it the request is refused with 429
//!   `rate_limited` and `Retry-After`. Estimates are counted by frame, since a batch
//!   costs what its frames cost; a batch larger than the whole burst could never pass
//!   and is refused with 400 instead, saying to send it in parts.
//! - Each stream may send `--ws-max-frame-rate` messages per second after a burst of
//!   `--ws-frame-burst` ([`FrameRate`]); past it the socket loop closes the stream
//!   (close code 4029, `crate::ws`).
//!
//! Decisions:
//! - The limiter is governor's (GCRA: a token bucket kept as one timestamp per key),
//!   called from the service, rather than tower_governor's layer: a layer runs before
//!   the handlers' extractors, so it would count requests whose credentials are then
//!   refused (a 429 where a 401 is due), could not weigh a batch by its frames (known
//!   only once the body is parsed), and answers with bodies of its own; here a refusal
//!   is a [`ServiceError`], answered as problem+json like every other error.
//! - The key is a `&str` ([`client_key`]): the caller's principal id (a stored
//!   client's id, or `config:<name>` for a configured one, so all the tokens of one
//!   client share its allowance), else, for the open mode's anonymous client, its
//!   address. Behind a proxy every anonymous client has the proxy's address and so
//!   shares one allowance: configure clients there.
//! - Memory: a keyed limiter holds one entry per key it has seen. A task started with
//!   the limits calls `retain_recent` every `defaults::RATE_LIMIT_SWEEP`, which drops
//!   the keys whose allowance has been whole again for one period (indistinguishable
//!   from a new client), so
//!   what is held is bounded by the clients of the last refill period and sweep. The
//!   task ends when the last handle to the limits is dropped (with the service).
//! - `Retry-After` is the limiter's earliest time for the request, rounded up to
//!   whole seconds and at least 1, so a client that waits that long is let through.
//! - A retry of a keyed write whose answer is stored costs no fit
//!   ([`Service::charge_fit`]): it is answered from the store, with no work done, and a
//!   client retrying after a lost answer must not be refused the answer it is owed.
//!   Whether it is one is read from the key alone, before the body (a retry with the
//!   key and another body is then refused 422 by the write, at no cost either).
use super::auth::Caller;
use super::idempotency::RetryKey;
use super::{Service, ServiceError};
use crate::config::{Config, RateLimit, defaults};
use governor::clock::{Clock, DefaultClock};
use governor::middleware::NoOpMiddleware;
use governor::state::keyed::DefaultKeyedStateStore;
use governor::{DefaultDirectRateLimiter, Quota, RateLimiter};
use std::net::IpAddr;
use std::num::NonZeroU32;
use std::sync::{Arc, Weak};
use std::time::Duration;
use tokio_util::sync::CancellationToken;

/// governor's quota for a limit that is on.
fn quota(limit: &RateLimit) -> Option<Quota> {
    let burst = NonZeroU32::new(limit.burst)?;
    Some(Quota::with_period(limit.period()?)?.allow_burst(burst))
}

/// Whole seconds to wait, rounded up, at least 1 (`Retry-After`).
fn whole_seconds(wait: Duration) -> u32 {
    let s = wait.as_secs() + u64::from(wait.subsec_nanos() > 0);
    u32::try_from(s.max(1)).unwrap_or(u32::MAX)
}

type KeyedLimiter<C> =
    RateLimiter<String, DefaultKeyedStateStore<String>, C, NoOpMiddleware<<C as Clock>::Instant>>;

/// One per-client limit: what it counts (for the refusal's words), the limit, and each
/// client's allowance.
pub struct KeyedLimit<C: Clock = DefaultClock> {
    what: &'static str,
    limit: RateLimit,
    limiter: KeyedLimiter<C>,
    clock: C,
}

impl KeyedLimit {
    /// `None` when the limit is off.
    pub fn new(what: &'static str, limit: RateLimit) -> Option<KeyedLimit> {
        KeyedLimit::with_clock(what, limit, DefaultClock::default())
    }
}

impl<C: Clock + Clone> KeyedLimit<C> {
    /// On a clock of the caller's (the tests' fake one).
    pub fn with_clock(what: &'static str, limit: RateLimit, clock: C) -> Option<KeyedLimit<C>> {
        let quota = quota(&limit)?;
        Some(KeyedLimit {
            what,
            limit,
            limiter: RateLimiter::new(quota, Default::default(), clock.clone()),
            clock,
        })
    }

    /// Takes `n` from `key`'s allowance, or refuses, saying when `n` will be there.
    pub fn take(&self, key: &str, n: u32) -> Result<(), ServiceError> {
        let Some(cells) = NonZeroU32::new(n) else {
            return Ok(());
        };
        match self.limiter.check_key_n(&key.to_owned(), cells) {
            Ok(Ok(())) => Ok(()),
            Ok(Err(not_until)) => Err(ServiceError::RateLimited {
                what: self.what,
                limit: self.limit,
                retry_after_s: whole_seconds(not_until.wait_time_from(self.clock.now())),
            }),
            Err(_) => Err(ServiceError::Invalid(format!(
                "{n} {} at once are more than this server takes from one client at once ({}); send them in parts",
                self.what, self.limit.burst
            ))),
        }
    }

    /// Forgets the clients whose allowance is whole again.
    pub fn sweep(&self) {
        self.limiter.retain_recent();
        self.limiter.shrink_to_fit();
    }

    /// Clients remembered now.
    pub fn clients(&self) -> usize {
        self.limiter.len()
    }
}

/// The key of a caller's allowance: its principal's id; for the open mode's anonymous
/// principal (no id), its address, an IPv6 one by its /64 (the block one host usually
/// gets), so that hopping within the block does not make new allowances;
/// `anonymous` when the transport knows no address.
pub fn client_key(caller: &Caller) -> String {
    if let Some(id) = &caller.principal.id {
        return format!("principal:{id}");
    }
    match caller.address.map(|ip| ip.to_canonical()) {
        Some(IpAddr::V4(v4)) => format!("ip:{v4}"),
        Some(IpAddr::V6(v6)) => {
            let s = v6.segments();
            format!("ip:{:x}:{:x}:{:x}:{:x}::/64", s[0], s[1], s[2], s[3])
        }
        None => "anonymous".into(),
    }
}

/// One stream's allowance of messages.
pub struct FrameRate {
    limiter: DefaultDirectRateLimiter,
    limit: RateLimit,
}

impl FrameRate {
    /// `None` when the limit is off.
    pub fn new(limit: RateLimit) -> Option<FrameRate> {
        Some(FrameRate {
            limiter: RateLimiter::direct(quota(&limit)?),
            limit,
        })
    }

    /// Takes one message from the allowance; false when there is none left.
    pub fn admit(&self) -> bool {
        self.limiter.check().is_ok()
    }

    /// The close frame's reason (under the 123 bytes a close reason may hold).
    pub fn close_reason(&self) -> String {
        format!("frame rate over {}", self.limit)
    }
}

/// The server's limits; cheap to clone (shared).
#[derive(Clone)]
pub struct Limits {
    inner: Arc<Inner>,
}

struct Inner {
    fits: Option<KeyedLimit>,
    estimates: Option<KeyedLimit>,
    frames: RateLimit,
    /// Ends the sweeper when the last handle is dropped.
    stop: CancellationToken,
}

impl Drop for Inner {
    fn drop(&mut self) {
        self.stop.cancel();
    }
}

impl Limits {
    /// The limits of `config`. Starts their sweeper on the current runtime when a
    /// per-client limit is on.
    pub fn start(config: &Config) -> Limits {
        let inner = Arc::new(Inner {
            fits: KeyedLimit::new("model fits", config.fit_limit),
            estimates: KeyedLimit::new("estimated frames", config.estimate_limit),
            frames: config.ws_frame_limit,
            stop: CancellationToken::new(),
        });
        if inner.fits.is_some() || inner.estimates.is_some() {
            sweep_every(
                Arc::downgrade(&inner),
                inner.stop.clone(),
                defaults::RATE_LIMIT_SWEEP,
            );
        }
        Limits { inner }
    }

    /// Takes one model fit from `key`'s allowance.
    pub fn fit(&self, key: &str) -> Result<(), ServiceError> {
        match &self.inner.fits {
            Some(l) => l.take(key, 1),
            None => Ok(()),
        }
    }

    /// Whether model fits are limited at all.
    pub fn fits_limited(&self) -> bool {
        self.inner.fits.is_some()
    }

    /// Takes a batch's frames from `key`'s allowance. A batch the service refuses for
    /// its size (none, or more than [`super::input::MAX_ESTIMATE_FRAMES`]) costs no work
    /// and is left to that refusal.
    pub fn estimate(&self, key: &str, frames: usize) -> Result<(), ServiceError> {
        let Some(l) = &self.inner.estimates else {
            return Ok(());
        };
        match u32::try_from(frames) {
            Ok(n) if (1..=super::input::MAX_ESTIMATE_FRAMES).contains(&frames) => l.take(key, n),
            _ => Ok(()),
        }
    }

    /// A new stream's allowance; `None` when streams are not limited.
    pub fn stream(&self) -> Option<FrameRate> {
        FrameRate::new(self.inner.frames)
    }
}

/// Sweeps the per-client limiters every `every` until `stop`, or until the limits are
/// gone.
fn sweep_every(inner: Weak<Inner>, stop: CancellationToken, every: Duration) {
    tokio::spawn(async move {
        let mut tick = tokio::time::interval(every);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        // The first tick is at once; there is nothing to sweep yet.
        tick.tick().await;
        loop {
            tokio::select! {
                () = stop.cancelled() => break,
                _ = tick.tick() => {}
            }
            let Some(inner) = inner.upgrade() else { break };
            for l in [&inner.fits, &inner.estimates].into_iter().flatten() {
                l.sweep();
            }
        }
    });
}

impl Service {
    /// Takes one model fit from the caller's allowance, unless `key` names a write of
    /// the caller's whose answer is stored (see the module's header): that retry is
    /// answered from the store.
    pub async fn charge_fit(
        &self,
        caller: &Caller,
        key: Option<&RetryKey>,
    ) -> Result<(), ServiceError> {
        if !self.limits.fits_limited() {
            return Ok(());
        }
        if let Some(key) = key
            && self.answered_before(&caller.principal, key).await?
        {
            return Ok(());
        }
        self.limits.fit(&client_key(caller))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::ProblemCode;
    use governor::clock::FakeRelativeClock;

    fn limit(
        clock: &FakeRelativeClock,
        per_second: f64,
        burst: u32,
    ) -> KeyedLimit<FakeRelativeClock> {
        KeyedLimit::with_clock(
            "model fits",
            RateLimit::new(per_second, burst),
            clock.clone(),
        )
        .unwrap()
    }

    fn retry_after(e: ServiceError) -> u32 {
        let p = e.problem();
        assert_eq!(p.code, ProblemCode::RateLimited, "{p}");
        assert_eq!(p.code.status(), 429);
        p.retry_after_s.expect("a Retry-After")
    }

    #[test]
    fn a_burst_then_refusal_with_a_retry_after_of_whole_seconds() {
        let clock = FakeRelativeClock::default();
        let l = limit(&clock, 0.5, 3);
        for _ in 0..3 {
            l.take("a", 1).unwrap();
        }
        // One comes back every 2 s.
        let e = l.take("a", 1).unwrap_err();
        assert!(
            e.to_string()
                .contains("too many model fits from this client: at most 0.5 per second (burst 3)"),
            "{e}"
        );
        assert_eq!(retry_after(e), 2);
        clock.advance(Duration::from_millis(1500));
        // 0.5 s left: rounded up to 1, never 0.
        assert_eq!(retry_after(l.take("a", 1).unwrap_err()), 1);
        clock.advance(Duration::from_millis(500));
        l.take("a", 1).unwrap();
        assert!(l.take("a", 1).is_err());
        // Another client has its own allowance.
        for _ in 0..3 {
            l.take("b", 1).unwrap();
        }
        assert!(l.take("b", 1).is_err());
    }

    #[test]
    fn batches_take_their_size_and_one_past_the_burst_is_a_400() {
        let clock = FakeRelativeClock::default();
        let l = limit(&clock, 10.0, 100);
        l.take("a", 60).unwrap();
        // 40 left: 50 more come back in 1 s.
        assert_eq!(retry_after(l.take("a", 50).unwrap_err()), 1);
        l.take("a", 40).unwrap();
        let e = l.take("a", 101).unwrap_err().problem();
        assert_eq!(e.code, ProblemCode::InvalidInput);
        assert!(e.detail.contains("send them in parts"), "{}", e.detail);
        // A wait of many seconds is said as such.
        assert_eq!(retry_after(l.take("a", 100).unwrap_err()), 10);
        l.take("a", 0).unwrap();
    }

    #[test]
    fn clients_whose_allowance_is_whole_again_are_forgotten() {
        let clock = FakeRelativeClock::default();
        let l = limit(&clock, 1.0, 2);
        l.take("a", 1).unwrap();
        l.take("b", 2).unwrap();
        assert_eq!(l.clients(), 2);
        l.sweep();
        assert_eq!(l.clients(), 2, "both still owe");
        // governor keeps a key one period past the time its allowance is whole (a's at
        // 1 s, b's at 2 s).
        clock.advance(Duration::from_millis(2500));
        l.sweep();
        assert_eq!(l.clients(), 1, "a is forgotten, b not yet");
        clock.advance(Duration::from_secs(1));
        l.sweep();
        assert_eq!(l.clients(), 0);
        // A forgotten client starts afresh: its whole burst.
        l.take("a", 2).unwrap();
    }

    #[test]
    fn keys_are_principals_else_addresses() {
        use crate::service::auth::Principal;
        let caller = |principal: Principal, ip: Option<&str>| Caller {
            principal,
            address: ip.map(|a| a.parse().unwrap()),
        };
        let named = Principal {
            id: Some("config:alice".into()),
            ..Principal::anonymous()
        };
        // A principal is itself, wherever it asks from.
        assert_eq!(
            client_key(&caller(named.clone(), Some("192.0.2.7"))),
            "principal:config:alice"
        );
        assert_eq!(
            client_key(&caller(named, Some("198.51.100.1"))),
            "principal:config:alice"
        );
        let anon = |ip| client_key(&caller(Principal::anonymous(), ip));
        assert_eq!(anon(Some("192.0.2.7")), "ip:192.0.2.7");
        // IPv6 by its /64; a v4-mapped address as the v4 one.
        assert_eq!(anon(Some("2001:db8:1:2:aaaa::1")), "ip:2001:db8:1:2::/64");
        assert_eq!(anon(Some("2001:db8:1:2:bbbb::9")), "ip:2001:db8:1:2::/64");
        assert_eq!(anon(Some("::ffff:192.0.2.7")), "ip:192.0.2.7");
        assert_eq!(anon(None), "anonymous");
    }

    #[test]
    fn a_stream_gets_its_burst_then_is_refused_and_says_its_rate() {
        // One message per 1000 s: the test cannot be fast or slow enough to matter.
        let r = FrameRate::new(RateLimit::new(0.001, 5)).unwrap();
        for _ in 0..5 {
            assert!(r.admit());
        }
        assert!(!r.admit());
        assert_eq!(
            r.close_reason(),
            "frame rate over 0.001 per second (burst 5)"
        );
        assert!(r.close_reason().len() <= 123);
        assert!(FrameRate::new(RateLimit::OFF).is_none());
    }

    #[tokio::test]
    async fn off_limits_let_everything_through_and_the_sweeper_ends_with_them() {
        let mut config = Config::new("127.0.0.1:0".parse().unwrap(), "sqlite::memory:", "t");
        config.fit_limit = RateLimit::OFF;
        config.estimate_limit = RateLimit::new(0.001, 20_000);
        let limits = Limits::start(&config);
        for _ in 0..1000 {
            limits.fit("a").unwrap();
        }
        limits.estimate("a", 10_000).unwrap();
        limits.estimate("a", 10_000).unwrap();
        assert_eq!(
            limits.estimate("a", 1).unwrap_err().problem().code,
            ProblemCode::RateLimited
        );
        // Sizes the service refuses anyway are not counted.
        limits.estimate("a", 0).unwrap();
        limits.estimate("a", 10_001).unwrap();
        let stop = limits.inner.stop.clone();
        assert!(!stop.is_cancelled());
        drop(limits);
        assert!(stop.is_cancelled());
    }
}
