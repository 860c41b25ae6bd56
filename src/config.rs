//! Server configuration, validated once at start and shared read-only.
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

/// How log lines are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum LogFormat {
    #[default]
    Text,
    Json,
}

/// Everything `handfit serve` is configured with (flags over environment over defaults).
#[derive(Debug, Clone)]
pub struct Config {
    pub addr: SocketAddr,
    /// e.g. `sqlite://handfit.db`.
    pub database_url: String,
    /// Bearer token for admin writes (generated at start when not given).
    pub admin_token: String,
    /// When non-empty, client endpoints need one of these.
    pub client_tokens: Vec<String>,
    /// Load `profiles/` at start into a database that has never held a base person.
    pub load_default_profiles: bool,
    /// Folder of the bundled profiles.
    pub profiles_dir: PathBuf,
    /// Browser origins allowed by CORS and by the WebSocket Origin check. Empty: none.
    pub allowed_origins: Vec<String>,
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
    pub log_format: LogFormat,
}

impl Config {
    /// Defaults for tests and embedding: port 0, in-memory-free temporary values set by caller.
    pub fn new(
        addr: SocketAddr,
        database_url: impl Into<String>,
        admin_token: impl Into<String>,
    ) -> Config {
        Config {
            addr,
            database_url: database_url.into(),
            admin_token: admin_token.into(),
            client_tokens: Vec::new(),
            load_default_profiles: true,
            profiles_dir: PathBuf::from("profiles"),
            allowed_origins: Vec::new(),
            max_sessions: 1024,
            body_limit: 8 * 1024 * 1024,
            ws_max_message: 64 * 1024,
            ws_idle_timeout: Duration::from_secs(30),
            ws_send_queue: 256,
            header_read_timeout: Duration::from_secs(5),
            log_format: LogFormat::Text,
        }
    }
}

impl Config {
    /// Refuses settings the server cannot honour, with what is wrong.
    pub fn check(&self) -> Result<(), String> {
        if self.admin_token.trim().is_empty() {
            return Err("the admin token is empty".into());
        }
        if self.client_tokens.iter().any(|t| t.trim().is_empty()) {
            return Err(
                "a client token is empty (check HANDFIT_CLIENT_TOKENS for stray commas)".into(),
            );
        }
        for o in &self.allowed_origins {
            let ok = (o.starts_with("http://") || o.starts_with("https://"))
                && !o.ends_with('/')
                && o.split("://")
                    .nth(1)
                    .is_some_and(|rest| !rest.is_empty() && !rest.contains('/'))
                && axum::http::HeaderValue::from_str(o).is_ok();
            if !ok {
                return Err(format!(
                    "allowed origin {o:?} is not an origin like https://admin.example.com (scheme, host, optional port; no path)"
                ));
            }
        }
        if self.max_sessions == 0 {
            return Err("--max-sessions must be at least 1".into());
        }
        if self.body_limit < 1024 {
            return Err("--body-limit must be at least 1024 bytes".into());
        }
        if self.ws_max_message < 1024 {
            return Err("the WebSocket message limit must be at least 1024 bytes".into());
        }
        if self.header_read_timeout.is_zero() || self.ws_idle_timeout.is_zero() {
            return Err("timeouts must be longer than zero".into());
        }
        Ok(())
    }
}
