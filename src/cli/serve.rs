//! `handfit serve`: flags and environment (flags win, then environment, then defaults),
//! logging, binding, and the start and stop of the server.
use super::CliError;
use crate::config::{Config, LogFormat};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

#[derive(Debug, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on.
    #[arg(long, env = "HANDFIT_ADDR", default_value = "127.0.0.1:8080")]
    pub addr: SocketAddr,
    /// SQLite database, created and migrated when missing.
    #[arg(
        long,
        env = "HANDFIT_DATABASE_URL",
        default_value = "sqlite://handfit.db"
    )]
    pub database_url: String,
    /// Bearer token for admin writes; generated (and logged once) when absent.
    #[arg(long, env = "HANDFIT_ADMIN_TOKEN", hide_env_values = true)]
    pub admin_token: Option<String>,
    /// Comma-separated tokens for client endpoints; open when none.
    #[arg(
        long,
        env = "HANDFIT_CLIENT_TOKENS",
        value_delimiter = ',',
        hide_env_values = true
    )]
    pub client_tokens: Vec<String>,
    /// Do not load the bundled profiles. Without this flag they are loaded at start
    /// into a database that has never held a base person (a new one), once: deleted
    /// ones do not come back at the next start.
    #[arg(long, env = "HANDFIT_NO_DEFAULT_PROFILES")]
    pub no_default_profiles: bool,
    /// Folder of the bundled `*.profile.json` base persons.
    #[arg(long, env = "HANDFIT_PROFILES_DIR", default_value = "profiles")]
    pub profiles_dir: PathBuf,
    /// Comma-separated browser origins allowed by CORS and the WebSocket Origin check.
    #[arg(long, env = "HANDFIT_ALLOWED_ORIGINS", value_delimiter = ',')]
    pub allowed_origins: Vec<String>,
    /// Streaming sessions at once; one more is refused with 503.
    #[arg(long, env = "HANDFIT_MAX_SESSIONS", default_value_t = 1024)]
    pub max_sessions: usize,
    /// Largest request body in bytes.
    #[arg(long, env = "HANDFIT_BODY_LIMIT", default_value_t = 8 * 1024 * 1024)]
    pub body_limit: usize,
    /// Largest WebSocket message in bytes (close 1009 past it).
    #[arg(long, env = "HANDFIT_WS_MAX_MESSAGE", default_value_t = 64 * 1024)]
    pub ws_max_message: usize,
    /// A silent WebSocket is pinged after this and closed after twice this (e.g. `30s`).
    #[arg(long, env = "HANDFIT_WS_IDLE_TIMEOUT", default_value = "30s", value_parser = humantime::parse_duration)]
    pub ws_idle_timeout: Duration,
    /// Outgoing messages a session may queue before it is closed as not reading.
    #[arg(long, env = "HANDFIT_WS_SEND_QUEUE", default_value_t = 256)]
    pub ws_send_queue: usize,
    /// A request head not complete by then closes the connection (e.g. `5s`).
    #[arg(long, env = "HANDFIT_HEADER_READ_TIMEOUT", default_value = "5s", value_parser = humantime::parse_duration)]
    pub header_read_timeout: Duration,
    /// Log line format (logs go to standard error).
    #[arg(long, env = "HANDFIT_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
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
    pub fn into_config(self) -> Result<(Config, bool), CliError> {
        let (admin_token, generated) = match self.admin_token {
            Some(t) => (t, false),
            None => (uuid::Uuid::new_v4().simple().to_string(), true),
        };
        let mut config = Config::new(self.addr, self.database_url, admin_token);
        config.client_tokens = self
            .client_tokens
            .into_iter()
            .map(|t| t.trim().to_string())
            .collect();
        config.load_default_profiles = !self.no_default_profiles;
        config.profiles_dir = self.profiles_dir;
        config.allowed_origins = self
            .allowed_origins
            .into_iter()
            .map(|o| o.trim().to_string())
            .filter(|o| !o.is_empty())
            .collect();
        config.max_sessions = self.max_sessions;
        config.body_limit = self.body_limit;
        config.ws_max_message = self.ws_max_message;
        config.ws_idle_timeout = self.ws_idle_timeout;
        config.ws_send_queue = self.ws_send_queue;
        config.header_read_timeout = self.header_read_timeout;
        config.log_format = self.log_format;
        config.check()?;
        Ok((config, generated))
    }
}

pub async fn run(args: ServeArgs) -> Result<(), CliError> {
    init_logging(args.log_format);
    let (config, generated) = args.into_config()?;
    let shutdown = crate::app::shutdown_signal();
    if generated {
        tracing::warn!(
            admin_token = %config.admin_token,
            "no admin token was configured, so one was generated for this run; it is shown only here (set --admin-token or HANDFIT_ADMIN_TOKEN to choose one)"
        );
    }
    let listener = tokio::net::TcpListener::bind(config.addr)
        .await
        .map_err(|e| format!("cannot listen on {}: {e}", config.addr))?;
    let addr = listener.local_addr()?;
    let state = crate::app::AppState::open(config).await?;
    {
        use std::io::Write;
        let mut out = std::io::stdout().lock();
        writeln!(out, "{}", crate::app::listening_line(addr))?;
        out.flush()?;
    }
    tracing::info!(%addr, "listening");
    crate::app::run(state, listener, shutdown).await?;
    Ok(())
}
