//! `quiver-server serve` (the default command): settings from flags over a
//! config file over defaults, the scene, the server core, and the QUIC driver.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use quiver_scene::{Scene, SceneError, library};

use super::config::{ConfigFileError, FileSettings};
use super::secrets::{self, SecretFileError};
use super::state_file::{self, StateFileError};
use super::step_budget::{self, Plan, SlowWorld, TooSlow};
use crate::core::{
    Authenticator, RateLimits, ResumeError, SavedState, ServerConfig, ServerCore, ServerError,
};
use crate::net::spectators::{DEFAULT_MAX_SPECTATORS, Feed};
use crate::net::{GateLimits, HttpEndpoint, Identity, NetError, RetryPolicy, Server, live};

pub const DEFAULT_BIND: &str = "127.0.0.1:4433";
pub const DEFAULT_DATA_DIR: &str = "./quiver-data";

/// The serve flags. Each can also be given as a `QUIVER_*` environment
/// variable (`--tick-hz` as `QUIVER_TICK_HZ`), the way orchestrators pass
/// settings; a flag wins over its variable, which wins over the config
/// file, which wins over the default.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on (UDP) [default: 127.0.0.1:4433]
    #[arg(long, value_name = "ADDR", env = "QUIVER_BIND")]
    pub bind: Option<SocketAddr>,
    /// A built-in scene or a scene file [default: the built-in default scene]
    #[arg(long, value_name = "NAME|FILE", env = "QUIVER_SCENE")]
    pub scene: Option<String>,
    /// Fixed steps per second [default: 60]
    #[arg(long, value_name = "HZ", env = "QUIVER_TICK_HZ")]
    pub tick_hz: Option<u32>,
    /// Snapshots per second, at most the tick rate [default: 30]
    #[arg(long, value_name = "HZ", env = "QUIVER_SNAPSHOT_HZ")]
    pub snapshot_hz: Option<u32>,
    /// Players at once [default: 1024]
    #[arg(long, value_name = "N", env = "QUIVER_MAX_CLIENTS")]
    pub max_clients: Option<usize>,
    /// Each client's snapshot bandwidth in kbit/s, 0 for no limit [default: 256]
    #[arg(long, value_name = "KBPS", env = "QUIVER_CLIENT_KBPS")]
    pub client_kbps: Option<u32>,
    /// Bodies farther than this many metres from a player's avatar are sent
    /// to that player rarely; 0 for no limit [default: the scene's
    /// `[network] interest_radius`, else a quarter of its width, at least 10]
    #[arg(long, value_name = "METRES", env = "QUIVER_INTEREST_RADIUS")]
    pub interest_radius: Option<f64>,
    /// Where the certificate (cert.der) and its key (key.der) live [default: ./quiver-data]
    #[arg(long, value_name = "DIR", env = "QUIVER_DATA_DIR")]
    pub data_dir: Option<PathBuf>,
    /// A TOML file with these settings (keys as the flags: `tick-hz = 60`)
    #[arg(long, value_name = "FILE", env = "QUIVER_CONFIG")]
    pub config: Option<PathBuf>,
    /// Admit only players with a connect token signed with this secret (see
    /// `quiver-server token`)
    #[arg(long, value_name = "FILE", env = "QUIVER_AUTH_SECRET_FILE")]
    pub auth_secret_file: Option<PathBuf>,
    /// Sessions presenting the token in this file may send admin commands
    #[arg(long, value_name = "FILE", env = "QUIVER_ADMIN_TOKEN_FILE")]
    pub admin_token_file: Option<PathBuf>,
    /// Accept anyone on a non-loopback address (no `--auth-secret-file`)
    #[arg(long, env = "QUIVER_INSECURE_OPEN")]
    pub insecure_open: bool,
    /// Input datagrams per second a connection may send before it is closed [default: 240]
    #[arg(long, value_name = "N", env = "QUIVER_MAX_INPUTS_PER_SEC")]
    pub max_inputs_per_sec: Option<u32>,
    /// Bytes per second a connection may send before it is closed [default: 65536]
    #[arg(long, value_name = "N", env = "QUIVER_MAX_BYTES_PER_SEC")]
    pub max_bytes_per_sec: Option<u32>,
    /// Save the world here on shutdown and every --save-every, and resume
    /// from it on start
    #[arg(long, value_name = "FILE", env = "QUIVER_STATE_FILE")]
    pub state_file: Option<PathBuf>,
    /// Time between saves of --state-file, at least 1 s (`30`, `30s`, `5m`) [default: 30s]
    #[arg(long, value_name = "DURATION", value_parser = quiver_flags::duration, env = "QUIVER_SAVE_EVERY")]
    pub save_every: Option<Duration>,
    /// When to answer a new address with a QUIC Retry (validating it before
    /// any handshake work) [default: always]
    #[arg(long, value_name = "WHEN", env = "QUIVER_QUIC_RETRY")]
    pub quic_retry: Option<RetryPolicy>,
    /// What to do when the world's step, measured before listening, takes
    /// longer than a tick [default: refuse]
    #[arg(long, value_name = "WHAT", env = "QUIVER_SLOW_WORLD")]
    pub slow_world: Option<SlowWorld>,
    /// Serve /healthz, /readyz, /metrics and the live view (/, /live) over HTTP here (off unless given;
    /// loopback unless the server is open to the network or --http-token-file)
    #[arg(long, value_name = "ADDR", env = "QUIVER_HTTP")]
    pub http: Option<SocketAddr>,
    /// HTTP requests other than /healthz and /readyz must carry
    /// `Authorization: Bearer` and the token in this file
    #[arg(long, value_name = "FILE", env = "QUIVER_HTTP_TOKEN_FILE")]
    pub http_token_file: Option<PathBuf>,
    /// Browsers watching the live view (`/` and `/live` on --http) at once;
    /// more are turned away [default: 8]
    #[arg(long, value_name = "N")]
    pub max_spectators: Option<usize>,
    /// Run as an Agones GameServer: Ready once listening, Health every
    /// second, player tracking, labels, Shutdown at the end (the SDK server
    /// on localhost:$AGONES_SDK_GRPC_PORT)
    #[arg(long, env = "QUIVER_AGONES")]
    pub agones: bool,
    /// How long to wait for the Agones SDK server at start [default: 30s]
    #[arg(long, value_name = "DURATION", value_parser = quiver_flags::duration, env = "QUIVER_AGONES_TIMEOUT")]
    pub agones_timeout: Option<Duration>,
    /// Stop once the server had players and then none for this long (the
    /// match is over: `30`, `30s`, `5m`)
    #[arg(long, value_name = "DURATION", value_parser = quiver_flags::duration, env = "QUIVER_EXIT_WHEN_EMPTY")]
    pub exit_when_empty: Option<Duration>,
}

/// The settings in force.
#[derive(Clone, Debug, PartialEq)]
pub struct ServeSettings {
    pub bind: SocketAddr,
    pub scene: String,
    pub tick_hz: u32,
    pub snapshot_hz: u32,
    pub max_clients: usize,
    pub client_kbps: u32,
    /// `None`: the scene's.
    pub interest_radius: Option<f64>,
    pub data_dir: PathBuf,
    pub auth_secret_file: Option<PathBuf>,
    pub admin_token_file: Option<PathBuf>,
    pub insecure_open: bool,
    pub limits: RateLimits,
    pub state_file: Option<PathBuf>,
    pub save_every: Duration,
    pub quic_retry: RetryPolicy,
    pub slow_world: SlowWorld,
    pub http: Option<SocketAddr>,
    pub http_token_file: Option<PathBuf>,
    pub max_spectators: usize,
    pub agones: bool,
    pub agones_timeout: Duration,
    pub exit_when_empty: Option<Duration>,
}

/// Seconds to wait for the Agones SDK server unless set.
pub const DEFAULT_AGONES_TIMEOUT_SECS: u64 = 30;

/// Seconds between saves of the state file unless set.
pub const DEFAULT_SAVE_EVERY_SECS: u64 = 30;

impl ServeSettings {
    /// Anyone may join a server reachable from elsewhere.
    pub fn is_open_to_the_network(&self) -> bool {
        self.auth_secret_file.is_none() && !self.bind.ip().is_loopback()
    }

    /// `--http` on another address than loopback needs the players' port to
    /// be on the network too, or a token for HTTP.
    fn check_http(&self) -> Result<(), ServeError> {
        match self.http {
            Some(http)
                if !http.ip().is_loopback()
                    && self.bind.ip().is_loopback()
                    && self.http_token_file.is_none() =>
            {
                Err(ServeError::OpenHttp(http))
            }
            _ => Ok(()),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error(transparent)]
    ConfigFile(#[from] ConfigFileError),
    #[error("cannot load the scene: {0}")]
    Scene(#[from] SceneError),
    #[error("cannot read the scene file {path}: {source}")]
    SceneFile {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Server(#[from] ServerError),
    #[error(transparent)]
    Net(#[from] NetError),
    #[error(transparent)]
    Secret(#[from] SecretFileError),
    #[error(
        "{0} is not a loopback address: without --auth-secret-file anyone could join; \
         give a secret, or --insecure-open to accept that"
    )]
    OpenBind(SocketAddr),
    #[error(transparent)]
    StateFile(#[from] StateFileError),
    #[error("cannot resume from {}: {source}", path.display())]
    Resume {
        path: PathBuf,
        #[source]
        source: ResumeError,
    },
    #[error("--save-every must be at least 1 second")]
    SaveEvery,
    #[error(
        "--http {0} is not a loopback address but the server only listens on loopback: \
         give --http-token-file, or bind --http to 127.0.0.1"
    )]
    OpenHttp(SocketAddr),
    #[error(transparent)]
    TooSlow(#[from] TooSlow),
    #[error("cannot measure the world's step: {0}")]
    StepProbe(#[source] std::io::Error),
    #[error("cannot lower the tick rate to {hz} Hz: {reason}")]
    LowerRate { hz: u32, reason: String },
}

impl ServeSettings {
    /// Flags over the config file (if any) over the defaults.
    pub fn resolve(args: &ServeArgs) -> Result<Self, ServeError> {
        let file = match &args.config {
            Some(path) => FileSettings::load(path)?,
            None => FileSettings::default(),
        };
        let defaults = ServerConfig::default();
        let limits = RateLimits {
            inputs_per_sec: args
                .max_inputs_per_sec
                .or(file.max_inputs_per_sec)
                .unwrap_or(defaults.limits.inputs_per_sec),
            bytes_per_sec: args
                .max_bytes_per_sec
                .or(file.max_bytes_per_sec)
                .unwrap_or(defaults.limits.bytes_per_sec),
            ..defaults.limits
        };
        let default_bind = SocketAddr::from(([127, 0, 0, 1], 4433));
        Ok(Self {
            bind: args.bind.or(file.bind).unwrap_or(default_bind),
            scene: args
                .scene
                .clone()
                .or(file.scene)
                .unwrap_or_else(|| library::DEFAULT.to_string()),
            tick_hz: args.tick_hz.or(file.tick_hz).unwrap_or(defaults.tick_hz),
            snapshot_hz: args
                .snapshot_hz
                .or(file.snapshot_hz)
                .unwrap_or(defaults.snapshot_hz),
            max_clients: args
                .max_clients
                .or(file.max_clients)
                .unwrap_or(defaults.max_clients),
            client_kbps: args
                .client_kbps
                .or(file.client_kbps)
                .unwrap_or(defaults.client_kbps),
            interest_radius: args.interest_radius.or(file.interest_radius),
            data_dir: args
                .data_dir
                .clone()
                .or(file.data_dir)
                .unwrap_or_else(|| PathBuf::from(DEFAULT_DATA_DIR)),
            auth_secret_file: args.auth_secret_file.clone().or(file.auth_secret_file),
            admin_token_file: args.admin_token_file.clone().or(file.admin_token_file),
            insecure_open: args.insecure_open || file.insecure_open.unwrap_or(false),
            limits,
            state_file: args.state_file.clone().or(file.state_file),
            save_every: args
                .save_every
                .or(file.save_every.map(Duration::from_secs))
                .unwrap_or(Duration::from_secs(DEFAULT_SAVE_EVERY_SECS)),
            quic_retry: args.quic_retry.or(file.quic_retry).unwrap_or_default(),
            slow_world: args.slow_world.or(file.slow_world).unwrap_or_default(),
            http: args.http.or(file.http),
            http_token_file: args.http_token_file.clone().or(file.http_token_file),
            max_spectators: args
                .max_spectators
                .or(file.max_spectators)
                .unwrap_or(DEFAULT_MAX_SPECTATORS),
            agones: args.agones || file.agones.unwrap_or(false),
            agones_timeout: args
                .agones_timeout
                .or(file.agones_timeout.map(Duration::from_secs))
                .unwrap_or(Duration::from_secs(DEFAULT_AGONES_TIMEOUT_SECS)),
            exit_when_empty: args
                .exit_when_empty
                .or(file.exit_when_empty.map(Duration::from_secs)),
        })
    }

    /// The core's configuration: these settings over its defaults, checked.
    pub fn server_config(&self) -> Result<ServerConfig, ServerError> {
        let config = ServerConfig {
            tick_hz: self.tick_hz,
            snapshot_hz: self.snapshot_hz,
            max_clients: self.max_clients,
            limits: self.limits,
            client_kbps: self.client_kbps,
            interest_radius: self.interest_radius,
            ..ServerConfig::default()
        };
        config.validate()?;
        Ok(config)
    }
}

/// A built-in scene's text, or a scene file's; and its name for messages.
fn scene_text(name_or_path: &str) -> Result<String, ServeError> {
    if let Some(text) = library::builtin(name_or_path) {
        return Ok(text.to_string());
    }
    if std::path::Path::new(name_or_path).exists() {
        return std::fs::read_to_string(name_or_path).map_err(|source| ServeError::SceneFile {
            path: name_or_path.to_string(),
            source,
        });
    }
    // The library's own error lists the built-in names.
    Err(library::load_scene(name_or_path)
        .err()
        .map(ServeError::Scene)
        .unwrap_or_else(|| ServeError::SceneFile {
            path: name_or_path.to_string(),
            source: std::io::ErrorKind::NotFound.into(),
        }))
}

/// The server core running the configured scene.
pub fn build_core(settings: &ServeSettings) -> Result<ServerCore, ServeError> {
    let mut config = settings.server_config()?;
    let text = scene_text(&settings.scene)?;
    let scene = Scene::from_str(&text, &settings.scene)?;
    // Flags and the config file come first, the scene's own radius after;
    // the scene's own limit holds whatever --max-clients allows.
    config.apply_scene(&scene).map_err(ServerError::from)?;
    let world = scene.build()?;
    let mut core = ServerCore::new(config, text, world)?;
    if let Some(path) = &settings.auth_secret_file {
        core.set_authenticator(Some(Authenticator::new(secrets::load_secret(path)?)));
    }
    if let Some(path) = &settings.admin_token_file {
        core.set_admin_token(Some(secrets::load_admin_token(path)?));
    }
    Ok(core)
}

/// Measures the step of the configured world at the configured rate
/// ([`step_budget`]) and decides how to start.
fn check_step(settings: &ServeSettings) -> Result<Plan, ServeError> {
    let tick_hz = settings.server_config()?.tick_hz;
    let text = scene_text(&settings.scene)?;
    let mut world = Scene::from_str(&text, &settings.scene)?.build()?;
    world
        .set_dt(1.0 / f64::from(tick_hz))
        .map_err(ServerError::from)?;
    let step = step_budget::measure(world).map_err(ServeError::StepProbe)?;
    let plan = step_budget::plan(step, tick_hz, settings.slow_world)?;
    match plan {
        Plan::AsAsked => tracing::info!("a step takes {step}: {tick_hz} Hz holds"),
        Plan::Lowered(hz) => tracing::warn!(
            "a step takes {step}, longer than a tick at {tick_hz} Hz: running at {hz} Hz \
             (--slow-world lower-rate)"
        ),
        Plan::Behind => tracing::warn!(
            "a step takes {step}, longer than a tick at {tick_hz} Hz: running at {tick_hz} Hz \
             anyway (--slow-world as-asked); steps the server cannot make are dropped"
        ),
    }
    Ok(plan)
}

/// Where a server went on from its state file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Resumed {
    pub tick: u64,
    /// [`SavedState::digest`](crate::core::SavedState::digest) of the live
    /// world right after resuming: equal to the file's when it matches exactly.
    pub state_sha256: String,
}

/// A server ready to run, and what it was made from.
#[derive(Debug)]
pub struct Started {
    pub server: Server,
    pub identity: Identity,
    pub resumed: Option<Resumed>,
    /// The HTTP endpoint, bound, when `--http` was given: add routes, then
    /// [`HttpEndpoint::spawn`] it.
    pub http: Option<HttpEndpoint>,
}

/// Everything up to listening: settings checked, identity loaded or made,
/// core built (and resumed from the state file if there is one), socket
/// bound. Must be called inside a tokio runtime.
pub fn start(settings: &ServeSettings) -> Result<Started, ServeError> {
    if settings.is_open_to_the_network() && !settings.insecure_open {
        return Err(ServeError::OpenBind(settings.bind));
    }
    if settings.save_every < Duration::from_secs(1) {
        return Err(ServeError::SaveEvery);
    }
    // Locked before anything is read, and held by the saver below for as
    // long as the server runs.
    let state_lock = match &settings.state_file {
        Some(path) => Some(state_file::lock(path)?),
        None => None,
    };
    settings.check_http()?;
    let plan = check_step(settings)?;
    let mut core = build_core(settings)?;
    if let Plan::Lowered(hz) = plan {
        core.set_tick_rate(hz)
            .map_err(|reason| ServeError::LowerRate { hz, reason })?;
    }
    let mut resumed = None;
    if let Some(path) = &settings.state_file
        && let Some(saved) = state_file::load(path)?
    {
        core.resume(&saved).map_err(|source| ServeError::Resume {
            path: path.clone(),
            source,
        })?;
        resumed = Some(Resumed {
            tick: core.tick_count(),
            state_sha256: core.save_state().digest(),
        });
    }
    let identity = Identity::load_or_create(&settings.data_dir)?;
    let mut server = Server::bind(settings.bind, core, &identity)?;
    server.set_gate_limits(GateLimits {
        retry: settings.quic_retry,
        ..GateLimits::default()
    });
    if let Some(path) = &settings.state_file {
        let path = path.clone();
        let save = move |state: &SavedState| {
            let _held = &state_lock;
            save_and_log(&path, state);
        };
        server.save_state_every(settings.save_every, Arc::new(save));
    }
    let http = match settings.http {
        Some(addr) => {
            // The viewer watches the very captures the players are sent.
            let feed = Feed::new(server.core(), &settings.scene, settings.max_spectators);
            server.spectate(feed.clone());
            let endpoint = HttpEndpoint::bind(addr, &server.telemetry())?.merge(live::routes(feed));
            Some(match &settings.http_token_file {
                Some(path) => endpoint.require_token(secrets::load_admin_token(path)?),
                None => endpoint,
            })
        }
        None => None,
    };
    Ok(Started {
        server,
        identity,
        resumed,
        http,
    })
}

/// Writes `state` to the state file at `path`, logging the outcome (the
/// server goes on either way: a failed save is retried at the next one).
fn save_and_log(path: &Path, state: &SavedState) {
    match state_file::save(path, state) {
        Ok(()) => tracing::info!(
            tick = state.tick,
            state_sha256 = state.digest(),
            "state saved to {}",
            path.display()
        ),
        Err(e) => tracing::error!("{e}"),
    }
}
