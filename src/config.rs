//! Server configuration: every default, written once ([`defaults`]), the validated
//! [`Config`] shared read-only by the server, rate limits ([`RateLimit`]), browser
//! origins in canonical form, and the certificate files of HTTPS ([`TlsFiles`]).
use std::net::{Ipv4Addr, SocketAddr};
use std::path::PathBuf;
use std::time::Duration;

/// The defaults of `handfit serve`, used by its flags and by [`Config::new`].
pub mod defaults {
    use std::time::Duration;

    pub const ADDR: &str = "127.0.0.1:8080";
    /// A SQLite file in the working directory, created and migrated when missing.
    pub const DATABASE_URL: &str = "sqlite://handfit.db";
    pub const MAX_SESSIONS: usize = 1024;
    /// Largest request body: a recording of ten trials of seven motions is about 3 MiB.
    pub const BODY_LIMIT: usize = 8 * 1024 * 1024;
    /// Largest WebSocket message: a frame is under 100 bytes.
    pub const WS_MAX_MESSAGE: usize = 64 * 1024;
    pub const WS_IDLE_TIMEOUT: Duration = Duration::from_secs(30);
    pub const WS_SEND_QUEUE: usize = 256;
    pub const HEADER_READ_TIMEOUT: Duration = Duration::from_secs(5);
    /// Largest request head (request line and headers), in bytes: a real client's is
    /// under 2 KiB. Past it hyper answers 431 and closes; without it, a head of up to
    /// hyper's read buffer (about 400 KiB) would be taken.
    pub const HEADER_LIMIT: usize = 64 * 1024;
    /// A request body must have arrived whole this long after its head: a 3 MiB
    /// recording needs 420 kbit/s for it.
    pub const BODY_READ_TIMEOUT: Duration = Duration::from_secs(60);
    /// Past [`BODY_RATE_GRACE`], a body must have come at this many bytes per second
    /// on average, so a trickle is closed long before the whole-body deadline.
    pub const BODY_MIN_RATE: u64 = 1024;
    /// How long a body may arrive slower than [`BODY_MIN_RATE`] (a slow start).
    pub const BODY_RATE_GRACE: Duration = Duration::from_secs(5);
    /// Bytes of request bodies the server holds at once, all requests together; a
    /// body that would go past it is answered 503. Eight bodies of the largest size.
    pub const INFLIGHT_BODY_LIMIT: usize = 8 * BODY_LIMIT;
    /// Smallest limits the server accepts: below them no real request fits.
    pub const MIN_BODY_LIMIT: usize = 1024;
    pub const MIN_WS_MAX_MESSAGE: usize = 1024;
    /// Records of finished sessions are kept this long ...
    pub const SESSION_RETENTION: Duration = crate::store::Retention::DEFAULT.max_age;
    /// ... and at most this many (the newest).
    pub const SESSION_RETENTION_ROWS: u64 = crate::store::Retention::DEFAULT.max_rows;
    pub const AUDIT_RETENTION: Duration = crate::store::AUDIT_RETENTION.max_age;
    pub const IDEMPOTENCY_TTL: Duration = crate::service::idempotency::DEFAULT_TTL;
    /// Model fits one client may start ([`FIT_BURST`] at once, then [`FIT_RATE`] per
    /// second): creating a calibration, enrolling trials into one, uploading or
    /// replacing a base person. Each fits a model, from milliseconds to about a second
    /// of CPU. A person calibrates once per session and enrols a few trials, and a
    /// script that onboards a group of users or a person who retries stays within the
    /// burst; a client that keeps on gets one fit per second, a small share of a core.
    pub const FIT_BURST: u32 = 30;
    pub const FIT_RATE: f64 = 1.0;
    /// Frames one client may have estimated over REST (`POST .../estimate`), counted by
    /// frame since a batch costs what its frames cost: ten batches of the largest size
    /// (10,000 frames, `service::input::MAX_ESTIMATE_FRAMES`) at once, 18 minutes of a
    /// 90 Hz glove, then one such batch per second, ten times what a stream may send
    /// ([`WS_MAX_FRAME_RATE`]). A tool that estimates whole recordings, or a client that
    /// posts frame by frame at a glove's rate, never meets it.
    pub const ESTIMATE_BURST: u32 = 100_000;
    pub const ESTIMATE_RATE: f64 = 10_000.0;
    /// Messages (frames, configs, anything) one stream may send per second: gloves send
    /// 50 to 200 Hz and VR runtimes run at 90 to 120 Hz, so 1000 per second is five
    /// times the fastest glove. The burst, one second's worth, lets a client catch up
    /// after a stall (a timer that fell behind and sends what it owes; `handfit load`
    /// does) and covers a recording of up to 1000 frames sent at once.
    pub const WS_MAX_FRAME_RATE: f64 = 1000.0;
    pub const WS_FRAME_BURST: u32 = 1000;
    /// How often the per-client limiters forget the clients whose allowance is whole
    /// again (those that have not been limited for a full refill), which bounds their
    /// memory by the clients of the last few minutes.
    pub const RATE_LIMIT_SWEEP: Duration = Duration::from_secs(60);
    /// How often a server with `--tls-cert` looks at the certificate and key files'
    /// modification times, and loads them again when either changed (SIGHUP loads
    /// them at once).
    pub const TLS_RELOAD_POLL: Duration = Duration::from_secs(2);
}

/// A rate limit: `burst` at once, then `per_second` (a token bucket; the rule is
/// `crate::service::limits`). `per_second` 0 turns it off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateLimit {
    pub per_second: f64,
    pub burst: u32,
}

impl RateLimit {
    pub const fn new(per_second: f64, burst: u32) -> RateLimit {
        RateLimit { per_second, burst }
    }

    /// No limit.
    pub const OFF: RateLimit = RateLimit::new(0.0, 1);

    pub fn is_on(&self) -> bool {
        self.per_second != 0.0
    }

    /// The time one unit of the allowance takes to come back; `None` when off or when
    /// the rate cannot be honoured (not a positive finite number, or a period outside
    /// 1 ns to a year).
    pub fn period(&self) -> Option<Duration> {
        if !(self.per_second.is_finite() && self.per_second > 0.0) {
            return None;
        }
        Duration::try_from_secs_f64(1.0 / self.per_second)
            .ok()
            .filter(|p| !p.is_zero() && *p <= Duration::from_secs(365 * 24 * 3600))
    }

    /// Refuses a limit that cannot be honoured, naming its flags.
    fn check(&self, rate_flag: &'static str, burst_flag: &'static str) -> Result<(), ConfigError> {
        if !self.is_on() {
            return Ok(());
        }
        if self.period().is_none() {
            return Err(ConfigError::BadRate(rate_flag));
        }
        if self.burst == 0 {
            return Err(ConfigError::NoBurst(burst_flag));
        }
        Ok(())
    }
}

impl std::fmt::Display for RateLimit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.is_on() {
            write!(f, "{} per second (burst {})", self.per_second, self.burst)
        } else {
            f.write_str("no limit")
        }
    }
}

/// The PEM files of `--tls-cert` and `--tls-key`: with them the server speaks HTTPS
/// and `wss://` only (`crate::tls`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsFiles {
    /// The certificate chain, the server's own certificate first.
    pub cert: PathBuf,
    /// Its private key (PKCS#8, PKCS#1 or SEC1).
    pub key: PathBuf,
}

impl TlsFiles {
    /// Both files or neither (an empty path counts as not given, as an environment
    /// variable set to nothing does); one alone is refused, naming the other.
    pub fn from_parts(
        cert: Option<PathBuf>,
        key: Option<PathBuf>,
    ) -> Result<Option<TlsFiles>, ConfigError> {
        let given = |p: Option<PathBuf>| p.filter(|p| !p.as_os_str().is_empty());
        const CERT: &str = "--tls-cert (HANDFIT_TLS_CERT)";
        const KEY: &str = "--tls-key (HANDFIT_TLS_KEY)";
        match (given(cert), given(key)) {
            (Some(cert), Some(key)) => Ok(Some(TlsFiles { cert, key })),
            (None, None) => Ok(None),
            (Some(_), None) => Err(ConfigError::TlsHalf {
                given: CERT,
                missing: KEY,
            }),
            (None, Some(_)) => Err(ConfigError::TlsHalf {
                given: KEY,
                missing: CERT,
            }),
        }
    }
}

/// How log lines are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum LogFormat {
    #[default]
    Text,
    Json,
}

/// Where the bundled base persons come from when a new database is created.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DefaultProfiles {
    /// Load none.
    None,
    /// The profiles compiled into the binary (the repository's `profiles/`), so a
    /// server started from any folder has them.
    Embedded,
    /// `*.profile.json` of this folder, for a deployment with its own.
    Dir(PathBuf),
}

/// Everything `handfit serve` is configured with (flags over environment over defaults).
#[derive(Debug, Clone)]
pub struct Config {
    pub addr: SocketAddr,
    /// e.g. `sqlite://handfit.db` or `postgres://user:password@host/db`.
    pub database_url: String,
    /// How long and how many finished sessions' records are kept.
    pub session_retention: crate::store::Retention,
    /// How long answers of writes sent with an `Idempotency-Key` are kept.
    pub idempotency_ttl: Duration,
    /// How long audit entries are kept (and at most how many).
    pub audit_retention: crate::store::Retention,
    /// Bearer token for admin writes (generated at start when not given).
    pub admin_token: String,
    /// When non-empty, client endpoints need one of these.
    pub client_tokens: Vec<String>,
    /// Loaded into a database that has never held a base person.
    pub default_profiles: DefaultProfiles,
    /// Browser origins allowed by CORS and by the WebSocket Origin check, canonical
    /// ([`Origin`]). Empty: none.
    pub allowed_origins: Vec<Origin>,
    /// Upgraded WebSocket sessions at once; one more is refused with 503.
    pub max_sessions: usize,
    /// Largest request body in bytes (413 past it).
    pub body_limit: usize,
    /// Largest WebSocket message in bytes (close 1009 past it).
    pub ws_max_message: usize,
    /// A silent WebSocket is pinged after this, and closed after twice this.
    pub ws_idle_timeout: Duration,
    /// Outgoing frames a session may queue before it is closed as not reading.
    pub ws_send_queue: usize,
    /// A request head that has not fully arrived by then closes the connection.
    pub header_read_timeout: Duration,
    /// A request body that has not wholly arrived by then is answered 408 and its
    /// connection closed.
    pub body_read_timeout: Duration,
    /// Past [`defaults::BODY_RATE_GRACE`], a body slower than this (bytes per second,
    /// on average since its head) is answered 408. 0: no minimum.
    pub body_min_rate: u64,
    /// Bytes of request bodies held at once by all requests together (503 past it).
    pub inflight_body_limit: usize,
    /// Model fits per client (429 past it).
    pub fit_limit: RateLimit,
    /// Frames estimated over REST per client (429 past it).
    pub estimate_limit: RateLimit,
    /// Messages per stream (the stream is closed with 4029 past it).
    pub ws_frame_limit: RateLimit,
    pub log_format: LogFormat,
    /// HTTPS with this certificate and key; plain HTTP when `None`.
    pub tls: Option<TlsFiles>,
}

/// A setting the server cannot honour.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConfigError {
    #[error("the admin token is empty")]
    EmptyAdminToken,
    #[error("a client token is empty (check HANDFIT_CLIENT_TOKENS for stray commas)")]
    EmptyClientToken,
    #[error(
        "allowed origin {0:?} is not an origin like https://admin.example.com (scheme http or https, host, optional port; no path)"
    )]
    BadOrigin(String),
    #[error(
        "expected an IP address and port such as {} (0.0.0.0:PORT listens on every interface), or localhost:PORT",
        defaults::ADDR
    )]
    BadAddr,
    #[error("--max-sessions must be at least 1")]
    NoSessions,
    #[error("--body-limit must be at least {} bytes", defaults::MIN_BODY_LIMIT)]
    BodyLimitTooSmall,
    #[error(
        "--ws-max-message must be at least {} bytes",
        defaults::MIN_WS_MAX_MESSAGE
    )]
    MessageLimitTooSmall,
    #[error("{0} must be longer than zero")]
    ZeroTimeout(&'static str),
    #[error(transparent)]
    ClientTokens(#[from] crate::service::auth::ConfiguredError),
    #[error("--session-retention-rows must be at least 1")]
    NoSessionRecords,
    #[error(
        "--inflight-body-limit must be at least --body-limit, or no body of the largest size could ever be read"
    )]
    InflightBelowBodyLimit,
    #[error(
        "{0} must be 0 (no limit) or a positive number per second, at most 1e9 and at least one a year"
    )]
    BadRate(&'static str),
    #[error("{0} must be at least 1")]
    NoBurst(&'static str),
    #[error(
        "{given} is set but {missing} is not: HTTPS needs both the certificate and its key (or neither, for plain HTTP)"
    )]
    TlsHalf {
        given: &'static str,
        missing: &'static str,
    },
}

impl Config {
    /// The defaults of [`defaults`] with the given address, database and admin token;
    /// the bundled profiles are the embedded ones.
    pub fn new(
        addr: SocketAddr,
        database_url: impl Into<String>,
        admin_token: impl Into<String>,
    ) -> Config {
        Config {
            addr,
            database_url: database_url.into(),
            session_retention: crate::store::Retention::DEFAULT,
            audit_retention: crate::store::AUDIT_RETENTION,
            idempotency_ttl: defaults::IDEMPOTENCY_TTL,
            admin_token: admin_token.into(),
            client_tokens: Vec::new(),
            default_profiles: DefaultProfiles::Embedded,
            allowed_origins: Vec::new(),
            max_sessions: defaults::MAX_SESSIONS,
            body_limit: defaults::BODY_LIMIT,
            ws_max_message: defaults::WS_MAX_MESSAGE,
            ws_idle_timeout: defaults::WS_IDLE_TIMEOUT,
            ws_send_queue: defaults::WS_SEND_QUEUE,
            header_read_timeout: defaults::HEADER_READ_TIMEOUT,
            body_read_timeout: defaults::BODY_READ_TIMEOUT,
            body_min_rate: defaults::BODY_MIN_RATE,
            inflight_body_limit: defaults::INFLIGHT_BODY_LIMIT,
            fit_limit: RateLimit::new(defaults::FIT_RATE, defaults::FIT_BURST),
            estimate_limit: RateLimit::new(defaults::ESTIMATE_RATE, defaults::ESTIMATE_BURST),
            ws_frame_limit: RateLimit::new(defaults::WS_MAX_FRAME_RATE, defaults::WS_FRAME_BURST),
            log_format: LogFormat::Text,
            tls: None,
        }
    }

    /// Refuses settings the server cannot honour, saying which.
    pub fn check(&self) -> Result<(), ConfigError> {
        if self.admin_token.trim().is_empty() {
            return Err(ConfigError::EmptyAdminToken);
        }
        if self.client_tokens.iter().any(|t| t.trim().is_empty()) {
            return Err(ConfigError::EmptyClientToken);
        }
        crate::service::auth::configured_clients(&self.client_tokens)?;
        if self.idempotency_ttl.is_zero() {
            return Err(ConfigError::ZeroTimeout("--idempotency-ttl"));
        }
        if self.audit_retention.max_age.is_zero() {
            return Err(ConfigError::ZeroTimeout("--audit-retention"));
        }
        if self.max_sessions == 0 {
            return Err(ConfigError::NoSessions);
        }
        if self.body_limit < defaults::MIN_BODY_LIMIT {
            return Err(ConfigError::BodyLimitTooSmall);
        }
        if self.ws_max_message < defaults::MIN_WS_MAX_MESSAGE {
            return Err(ConfigError::MessageLimitTooSmall);
        }
        if self.header_read_timeout.is_zero() {
            return Err(ConfigError::ZeroTimeout("--header-read-timeout"));
        }
        if self.ws_idle_timeout.is_zero() {
            return Err(ConfigError::ZeroTimeout("--ws-idle-timeout"));
        }
        if self.session_retention.max_age.is_zero() {
            return Err(ConfigError::ZeroTimeout("--session-retention"));
        }
        if self.session_retention.max_rows == 0 {
            return Err(ConfigError::NoSessionRecords);
        }
        if self.body_read_timeout.is_zero() {
            return Err(ConfigError::ZeroTimeout("--body-read-timeout"));
        }
        if self.inflight_body_limit < self.body_limit {
            return Err(ConfigError::InflightBelowBodyLimit);
        }
        self.fit_limit.check("--fit-rate", "--fit-burst")?;
        self.estimate_limit
            .check("--estimate-rate", "--estimate-burst")?;
        self.ws_frame_limit
            .check("--ws-max-frame-rate", "--ws-frame-burst")?;
        Ok(())
    }
}

/// The address to listen on (`--addr`): an IP address and port, or `localhost:PORT`,
/// taken as the IPv4 loopback that the default address and the tools' default URL
/// use. Other host names are refused rather than resolved: a listening address names
/// an interface, and a name with several addresses would pick one of them silently.
pub fn parse_addr(text: &str) -> Result<SocketAddr, ConfigError> {
    let text = text.trim();
    if let Ok(addr) = text.parse() {
        return Ok(addr);
    }
    match text.rsplit_once(':') {
        Some((host, port)) if host.eq_ignore_ascii_case("localhost") => port
            .parse()
            .map(|port| SocketAddr::from((Ipv4Addr::LOCALHOST, port)))
            .map_err(|_| ConfigError::BadAddr),
        _ => Err(ConfigError::BadAddr),
    }
}

/// A browser origin in canonical form: lower-case scheme and host, the port only when
/// it is not the scheme's default, so `https://Host:443` and `https://host` are one.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Origin(String);

impl Origin {
    /// Parses `scheme://host[:port]` (http or https; no path, query or user part).
    /// A trailing `/` is tolerated, as browsers never send one but people type it.
    pub fn parse(text: &str) -> Result<Origin, ConfigError> {
        let bad = || ConfigError::BadOrigin(text.to_string());
        let t = text.trim();
        let t = t.strip_suffix('/').unwrap_or(t);
        let (scheme, rest) = t.split_once("://").ok_or_else(bad)?;
        let scheme = scheme.to_ascii_lowercase();
        let default_port = match scheme.as_str() {
            "http" => 80,
            "https" => 443,
            _ => return Err(bad()),
        };
        if rest.is_empty()
            || rest.contains(['/', '?', '#', '@'])
            || rest.contains(char::is_whitespace)
        {
            return Err(bad());
        }
        let (host, port) = match rest.rsplit_once(':') {
            // An IPv6 literal without a port ends in `]`.
            Some((h, p)) if !p.contains(']') => {
                let port: u16 = p.parse().map_err(|_| bad())?;
                (h, Some(port))
            }
            _ => (rest, None),
        };
        if host.is_empty() {
            return Err(bad());
        }
        let host = host.to_ascii_lowercase();
        let origin = match port {
            Some(p) if p != default_port => format!("{scheme}://{host}:{p}"),
            _ => format!("{scheme}://{host}"),
        };
        if axum::http::HeaderValue::from_str(&origin).is_err() {
            return Err(bad());
        }
        Ok(Origin(origin))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// True when this origin is the server's own as a request's `Host` header names it
    /// (`host[:port]`): a page the server served itself, which needs no listing.
    pub fn is_host(&self, host: &str) -> bool {
        let scheme = self.0.split("://").next().unwrap_or("http");
        Origin::parse(&format!("{scheme}://{}", host.trim())).is_ok_and(|o| &o == self)
    }
}

impl std::fmt::Display for Origin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn origins_are_compared_in_canonical_form() {
        let a = Origin::parse("https://Admin.Example.com:443").unwrap();
        assert_eq!(a.as_str(), "https://admin.example.com");
        assert_eq!(a, Origin::parse("https://admin.example.com/").unwrap());
        assert_eq!(
            Origin::parse("http://localhost:8080").unwrap().as_str(),
            "http://localhost:8080"
        );
        assert_eq!(
            Origin::parse("http://h:80").unwrap(),
            Origin::parse("http://h").unwrap()
        );
        assert_ne!(
            Origin::parse("http://h:443").unwrap(),
            Origin::parse("https://h").unwrap()
        );
        let own = Origin::parse("http://127.0.0.1:8080").unwrap();
        assert!(own.is_host("127.0.0.1:8080"));
        assert!(!own.is_host("127.0.0.1:8081"));
        assert!(
            Origin::parse("https://panel.example")
                .unwrap()
                .is_host("Panel.Example:443")
        );
        assert!(!own.is_host("evil/../x"));
        assert_eq!(
            Origin::parse("http://[::1]:8080").unwrap().as_str(),
            "http://[::1]:8080"
        );
        for bad in [
            "admin.example.com",
            "ftp://h",
            "https://",
            "https://h/path",
            "https://h:99999",
            "https://u@h",
            "https://h?x",
        ] {
            assert!(Origin::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn addresses_are_ip_addresses_or_localhost() {
        assert_eq!(
            parse_addr(defaults::ADDR).unwrap().to_string(),
            defaults::ADDR
        );
        assert_eq!(parse_addr("[::1]:80").unwrap().to_string(), "[::1]:80");
        assert_eq!(
            parse_addr("LocalHost:8081").unwrap(),
            SocketAddr::from((Ipv4Addr::LOCALHOST, 8081))
        );
        for bad in ["localhost", "localhost:99999", "example.com:80", "8080", ""] {
            assert_eq!(parse_addr(bad), Err(ConfigError::BadAddr), "{bad}");
        }
    }

    #[test]
    fn tls_needs_both_files_or_neither() {
        let p = |s: &str| Some(PathBuf::from(s));
        assert_eq!(
            TlsFiles::from_parts(p("c.pem"), p("k.pem")),
            Ok(Some(TlsFiles {
                cert: "c.pem".into(),
                key: "k.pem".into()
            }))
        );
        assert_eq!(TlsFiles::from_parts(None, None), Ok(None));
        assert_eq!(TlsFiles::from_parts(p(""), p("")), Ok(None));
        let only_cert = TlsFiles::from_parts(p("c.pem"), p("")).unwrap_err();
        assert_eq!(
            only_cert.to_string(),
            "--tls-cert (HANDFIT_TLS_CERT) is set but --tls-key (HANDFIT_TLS_KEY) is not: HTTPS needs both the certificate and its key (or neither, for plain HTTP)"
        );
        let only_key = TlsFiles::from_parts(None, p("k.pem")).unwrap_err();
        assert!(
            only_key.to_string().starts_with(
                "--tls-key (HANDFIT_TLS_KEY) is set but --tls-cert (HANDFIT_TLS_CERT) is not"
            ),
            "{only_key}"
        );
    }

    #[test]
    fn check_names_what_is_wrong() {
        let base = Config::new("127.0.0.1:0".parse().unwrap(), "sqlite::memory:", "t");
        assert_eq!(base.check(), Ok(()));
        let mut c = base.clone();
        c.admin_token = " ".into();
        assert_eq!(c.check(), Err(ConfigError::EmptyAdminToken));
        let mut c = base.clone();
        c.max_sessions = 0;
        assert_eq!(c.check(), Err(ConfigError::NoSessions));
        let mut c = base.clone();
        c.session_retention.max_rows = 0;
        assert_eq!(c.check(), Err(ConfigError::NoSessionRecords));
        let mut c = base.clone();
        c.inflight_body_limit = c.body_limit - 1;
        assert_eq!(c.check(), Err(ConfigError::InflightBelowBodyLimit));
        let mut c = base.clone();
        c.fit_limit = RateLimit::new(f64::NAN, 3);
        assert_eq!(c.check(), Err(ConfigError::BadRate("--fit-rate")));
        c.fit_limit = RateLimit::new(-1.0, 3);
        assert_eq!(c.check(), Err(ConfigError::BadRate("--fit-rate")));
        c.fit_limit = RateLimit::new(1e12, 3);
        assert_eq!(c.check(), Err(ConfigError::BadRate("--fit-rate")));
        c.fit_limit = RateLimit::new(0.5, 0);
        assert_eq!(c.check(), Err(ConfigError::NoBurst("--fit-burst")));
        // Off: the burst is not looked at.
        c.fit_limit = RateLimit::new(0.0, 0);
        assert_eq!(c.check(), Ok(()));
        let mut c = base;
        c.ws_idle_timeout = Duration::ZERO;
        assert_eq!(
            c.check().unwrap_err().to_string(),
            "--ws-idle-timeout must be longer than zero"
        );
    }
}
