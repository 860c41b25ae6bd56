//! `handfit serve`: flags and environment (flags win, then environment, then defaults),
//! logging, binding, and the start and stop of the server.
use super::CliError;
use crate::config::{
    Config, ConfigError, DefaultProfiles, LogFormat, Origin, RateLimit, TlsFiles, defaults,
};
use std::net::SocketAddr;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on: an IP address and port, or `localhost:PORT`.
    #[arg(long, env = "HANDFIT_ADDR", default_value = defaults::ADDR, value_parser = crate::config::parse_addr)]
    pub addr: SocketAddr,
    /// The database: `sqlite://FILE` (created and migrated when missing) or
    /// `postgres://USER:PASSWORD@HOST:PORT/DB` (migrated; for several servers on one
    /// database). Given twice, the last one counts.
    #[arg(long, env = "HANDFIT_DATABASE_URL", default_value = defaults::DATABASE_URL, overrides_with = "database_url", hide_env_values = true)]
    pub database_url: String,
    /// Records of finished sessions older than this are deleted (e.g. `30d`, `12h`).
    #[arg(long, env = "HANDFIT_SESSION_RETENTION", default_value_t = defaults::SESSION_RETENTION.into())]
    pub session_retention: humantime::Duration,
    /// At most this many records of finished sessions are kept (the newest).
    #[arg(long, env = "HANDFIT_SESSION_RETENTION_ROWS", default_value_t = defaults::SESSION_RETENTION_ROWS)]
    pub session_retention_rows: u64,
    /// Bearer token for admin writes; generated (and logged once) when absent.
    #[arg(long, env = "HANDFIT_ADMIN_TOKEN", hide_env_values = true)]
    pub admin_token: Option<String>,
    /// Comma-separated tokens for client endpoints, each a principal of its own:
    /// `name:token`, or a bare token named by its position (`client-1`, ...). Client
    /// endpoints are open when none are given and no client is stored.
    #[arg(
        long,
        env = "HANDFIT_CLIENT_TOKENS",
        value_delimiter = ',',
        hide_env_values = true
    )]
    pub client_tokens: Vec<String>,
    /// Answers of writes sent with an `Idempotency-Key` are kept this long (a retry
    /// after it is a new request).
    #[arg(long, env = "HANDFIT_IDEMPOTENCY_TTL", default_value_t = defaults::IDEMPOTENCY_TTL.into())]
    pub idempotency_ttl: humantime::Duration,
    /// Audit entries older than this are deleted (e.g. `365d`).
    #[arg(long, env = "HANDFIT_AUDIT_RETENTION", default_value_t = defaults::AUDIT_RETENTION.into())]
    pub audit_retention: humantime::Duration,
    /// Do not load the bundled profiles. Without this flag they are loaded at start
    /// into a database that has never held a base person (a new one), once: deleted
    /// ones do not come back at the next start.
    #[arg(long, env = "HANDFIT_NO_DEFAULT_PROFILES")]
    pub no_default_profiles: bool,
    /// Load the bundled base persons from this folder's `*.profile.json` instead of the
    /// ones built into the binary.
    #[arg(long, env = "HANDFIT_PROFILES_DIR")]
    pub profiles_dir: Option<PathBuf>,
    /// Comma-separated browser origins allowed by CORS and the WebSocket Origin check.
    #[arg(long, env = "HANDFIT_ALLOWED_ORIGINS", value_delimiter = ',')]
    pub allowed_origins: Vec<String>,
    /// Streaming sessions at once; one more is refused with 503.
    #[arg(long, env = "HANDFIT_MAX_SESSIONS", default_value_t = defaults::MAX_SESSIONS)]
    pub max_sessions: usize,
    /// Largest request body in bytes.
    #[arg(long, env = "HANDFIT_BODY_LIMIT", default_value_t = defaults::BODY_LIMIT)]
    pub body_limit: usize,
    /// Largest WebSocket message in bytes (close 1009 past it).
    #[arg(long, env = "HANDFIT_WS_MAX_MESSAGE", default_value_t = defaults::WS_MAX_MESSAGE)]
    pub ws_max_message: usize,
    /// A silent WebSocket is pinged after this and closed after twice this (e.g. `30s`).
    #[arg(long, env = "HANDFIT_WS_IDLE_TIMEOUT", default_value_t = defaults::WS_IDLE_TIMEOUT.into())]
    pub ws_idle_timeout: humantime::Duration,
    /// Outgoing messages a session may queue before it is closed as not reading.
    #[arg(long, env = "HANDFIT_WS_SEND_QUEUE", default_value_t = defaults::WS_SEND_QUEUE)]
    pub ws_send_queue: usize,
    /// A request head not complete by then closes the connection (e.g. `5s`).
    #[arg(long, env = "HANDFIT_HEADER_READ_TIMEOUT", default_value_t = defaults::HEADER_READ_TIMEOUT.into())]
    pub header_read_timeout: humantime::Duration,
    /// A request body not wholly received by then is answered 408 and its connection
    /// closed (e.g. `60s`).
    #[arg(long, env = "HANDFIT_BODY_READ_TIMEOUT", default_value_t = defaults::BODY_READ_TIMEOUT.into())]
    pub body_read_timeout: humantime::Duration,
    /// Slowest request body accepted, in bytes per second on average, once the first
    /// 5 s have passed (408 below it); 0 for no minimum.
    #[arg(long, env = "HANDFIT_BODY_MIN_RATE", default_value_t = defaults::BODY_MIN_RATE)]
    pub body_min_rate: u64,
    /// Bytes of request bodies held in memory at once, all requests together; a body
    /// that would go past it is answered 503 with Retry-After.
    #[arg(long, env = "HANDFIT_INFLIGHT_BODY_LIMIT", default_value_t = defaults::INFLIGHT_BODY_LIMIT)]
    pub inflight_body_limit: usize,
    /// Model fits (creating a calibration, enrolling trials, uploading or replacing a
    /// base person) per second per client, after the burst; past it, 429 with
    /// Retry-After. 0: no limit.
    #[arg(long, env = "HANDFIT_FIT_RATE", default_value_t = defaults::FIT_RATE)]
    pub fit_rate: f64,
    /// Model fits a client may start at once.
    #[arg(long, env = "HANDFIT_FIT_BURST", default_value_t = defaults::FIT_BURST)]
    pub fit_burst: u32,
    /// Frames estimated over REST (`POST /v1/calibrations/{id}/estimate`) per second per
    /// client, after the burst; past it, 429 with Retry-After. 0: no limit.
    #[arg(long, env = "HANDFIT_ESTIMATE_RATE", default_value_t = defaults::ESTIMATE_RATE)]
    pub estimate_rate: f64,
    /// Frames a client may have estimated over REST at once (a larger batch is refused
    /// with 400: send it in parts).
    #[arg(long, env = "HANDFIT_ESTIMATE_BURST", default_value_t = defaults::ESTIMATE_BURST)]
    pub estimate_burst: u32,
    /// Messages per second one stream may send, after the burst; past it the stream is
    /// closed with 4029. 0: no limit.
    #[arg(long, env = "HANDFIT_WS_MAX_FRAME_RATE", default_value_t = defaults::WS_MAX_FRAME_RATE)]
    pub ws_max_frame_rate: f64,
    /// Messages one stream may send at once.
    #[arg(long, env = "HANDFIT_WS_FRAME_BURST", default_value_t = defaults::WS_FRAME_BURST)]
    pub ws_frame_burst: u32,
    /// Log line format (logs go to standard error).
    #[arg(long, env = "HANDFIT_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
    /// Serve HTTPS and wss:// with this PEM certificate chain (the server's certificate
    /// first); needs --tls-key. Reloaded on SIGHUP and when the file changes.
    #[arg(long, env = "HANDFIT_TLS_CERT", value_name = "FILE")]
    pub tls_cert: Option<PathBuf>,
    /// The PEM private key of --tls-cert (PKCS#8, PKCS#1 or SEC1).
    #[arg(long, env = "HANDFIT_TLS_KEY", value_name = "FILE")]
    pub tls_key: Option<PathBuf>,
}

/// Why `handfit serve` could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("cannot listen on {addr}")]
    Listen {
        addr: SocketAddr,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Serve(#[from] crate::state::ServeError),
    #[error(transparent)]
    Tls(#[from] crate::tls::TlsError),
    #[error("cannot write to standard output")]
    Stdout(#[source] std::io::Error),
}

fn init_logging(format: LogFormat) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        // Colours only for a person at a terminal, not for files and log collectors.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()));
    // Another command of the same process may have set one already (tests).
    let _ = match format {
        LogFormat::Text => builder.try_init(),
        LogFormat::Json => builder.json().try_init(),
    };
}

impl ServeArgs {
    /// The configuration, and whether the admin token was generated here.
    pub fn into_config(self) -> Result<(Config, bool), ConfigError> {
        let (admin_token, generated) = match self.admin_token {
            Some(t) => (t, false),
            None => (uuid::Uuid::new_v4().simple().to_string(), true),
        };
        let mut config = Config::new(self.addr, self.database_url, admin_token);
        config.session_retention = crate::store::Retention {
            max_age: self.session_retention.into(),
            max_rows: self.session_retention_rows,
        };
        config.idempotency_ttl = self.idempotency_ttl.into();
        config.audit_retention = crate::store::Retention {
            max_age: self.audit_retention.into(),
            ..crate::store::AUDIT_RETENTION
        };
        config.client_tokens = self
            .client_tokens
            .into_iter()
            .map(|t| t.trim().to_string())
            .collect();
        config.default_profiles = match (self.no_default_profiles, self.profiles_dir) {
            (true, _) => DefaultProfiles::None,
            (false, Some(dir)) => DefaultProfiles::Dir(dir),
            (false, None) => DefaultProfiles::Embedded,
        };
        config.allowed_origins = self
            .allowed_origins
            .iter()
            .map(|o| o.trim())
            .filter(|o| !o.is_empty())
            .map(Origin::parse)
            .collect::<Result<_, _>>()?;
        config.max_sessions = self.max_sessions;
        config.body_limit = self.body_limit;
        config.ws_max_message = self.ws_max_message;
        config.ws_idle_timeout = self.ws_idle_timeout.into();
        config.ws_send_queue = self.ws_send_queue;
        config.header_read_timeout = self.header_read_timeout.into();
        config.body_read_timeout = self.body_read_timeout.into();
        config.body_min_rate = self.body_min_rate;
        config.inflight_body_limit = self.inflight_body_limit;
        config.fit_limit = RateLimit::new(self.fit_rate, self.fit_burst);
        config.estimate_limit = RateLimit::new(self.estimate_rate, self.estimate_burst);
        config.ws_frame_limit = RateLimit::new(self.ws_max_frame_rate, self.ws_frame_burst);
        config.log_format = self.log_format;
        config.tls = TlsFiles::from_parts(self.tls_cert, self.tls_key)?;
        config.check()?;
        Ok((config, generated))
    }
}

pub async fn run(args: ServeArgs) -> Result<(), CliError> {
    init_logging(args.log_format);
    Ok(start(args).await?)
}

async fn start(args: ServeArgs) -> Result<(), StartError> {
    let (config, generated) = args.into_config()?;
    let shutdown = crate::app::shutdown_signal();
    if generated {
        tracing::warn!(
            admin_token = %config.admin_token,
            "no admin token was configured, so one was generated for this run; it is shown only here (set --admin-token or HANDFIT_ADMIN_TOKEN to choose one)"
        );
    }
    // Before anything else is opened, so that a bad file stops the start at once; and
    // SIGHUP reloads rather than ends the process from here on.
    let tls = config
        .tls
        .clone()
        .map(crate::tls::TlsServer::load)
        .transpose()?;
    let addr = config.addr;
    let listener = tokio::net::TcpListener::bind(addr)
        .await
        .map_err(|source| StartError::Listen { addr, source })?;
    let addr = listener
        .local_addr()
        .map_err(|source| StartError::Listen { addr, source })?;
    let mut server = crate::app::Server::open(config).await?;
    if !server.state().service.access.clients_need_tokens() && !addr.ip().is_loopback() {
        tracing::warn!(
            %addr,
            "client endpoints are open (no client tokens are configured and no client is stored) on an address other machines can reach: anyone there can read and delete every calibration; give --client-tokens or create clients with POST /v1/clients"
        );
    }
    let https = tls.is_some();
    if let Some(tls) = tls {
        tracing::info!(
            cert = %tls.files().cert.display(),
            key = %tls.files().key.display(),
            "serving HTTPS and wss:// only; plain HTTP on this port is answered 400"
        );
        server = server.with_tls(tls);
    }
    {
        use std::io::Write;
        let mut out = std::io::stdout().lock();
        writeln!(out, "{}", crate::app::listening_line(addr, https)).map_err(StartError::Stdout)?;
        out.flush().map_err(StartError::Stdout)?;
    }
    tracing::info!(%addr, https, "listening");
    server.serve(listener, shutdown).await;
    Ok(())
}
