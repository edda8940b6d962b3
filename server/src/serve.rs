//! `quiver-server serve` (the default command): settings from flags over a
//! config file over defaults, the scene, the server core, and the QUIC driver.

use std::net::SocketAddr;
use std::path::PathBuf;

use quiver_shared::scene::{AvatarShape, Scene, SceneError, library};

use crate::config::{ConfigFileError, FileSettings};
use crate::core::{ServerConfig, ServerCore, ServerError};
use crate::net::{Identity, NetError, Server};

pub const DEFAULT_BIND: &str = "127.0.0.1:4433";
pub const DEFAULT_DATA_DIR: &str = "./quiver-data";

/// The serve flags; each overrides the config file, which overrides the default.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on (UDP) [default: 127.0.0.1:4433]
    #[arg(long, value_name = "ADDR")]
    pub bind: Option<SocketAddr>,
    /// A built-in scene or a scene file [default: the built-in default scene]
    #[arg(long, value_name = "NAME|FILE")]
    pub scene: Option<String>,
    /// Fixed steps per second [default: 60]
    #[arg(long, value_name = "HZ")]
    pub tick_hz: Option<u32>,
    /// Snapshots per second, at most the tick rate [default: 30]
    #[arg(long, value_name = "HZ")]
    pub snapshot_hz: Option<u32>,
    /// Players at once [default: 1024]
    #[arg(long, value_name = "N")]
    pub max_clients: Option<usize>,
    /// Each client's snapshot bandwidth in kbit/s, 0 for no limit [default: 256]
    #[arg(long, value_name = "KBPS")]
    pub client_kbps: Option<u32>,
    /// Where the certificate (cert.der) and its key (key.der) live [default: ./quiver-data]
    #[arg(long, value_name = "DIR")]
    pub data_dir: Option<PathBuf>,
    /// A TOML file with these settings (keys as the flags: `tick-hz = 60`)
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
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
    pub data_dir: PathBuf,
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
}

impl ServeSettings {
    /// Flags over the config file (if any) over the defaults.
    pub fn resolve(args: &ServeArgs) -> Result<Self, ServeError> {
        let file = match &args.config {
            Some(path) => FileSettings::load(path)?,
            None => FileSettings::default(),
        };
        let defaults = ServerConfig::default();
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
            data_dir: args
                .data_dir
                .clone()
                .or(file.data_dir)
                .unwrap_or_else(|| PathBuf::from(DEFAULT_DATA_DIR)),
        })
    }

    /// The core's configuration: these settings over its defaults, checked.
    pub fn server_config(&self) -> Result<ServerConfig, ServerError> {
        let config = ServerConfig {
            tick_hz: self.tick_hz,
            snapshot_hz: self.snapshot_hz,
            max_clients: self.max_clients,
            client_kbps: self.client_kbps,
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
    if let Some(template) = scene.avatar() {
        // The scene's avatar: its size, mass and spawn points. (A capsule
        // template is approximated by a sphere of its radius.)
        config.avatar.spec.radius = match template.shape {
            AvatarShape::Sphere { radius } | AvatarShape::Capsule { radius, .. } => radius,
        };
        config.avatar.spec.mass = template.mass;
        config.avatar.spawn = template.spawn.clone();
        config.validate().map_err(ServerError::from)?;
    }
    let world = scene.build()?;
    Ok(ServerCore::new(config, text, world)?)
}

/// Everything up to listening: settings checked, identity loaded or made,
/// core built, socket bound. Must be called inside a tokio runtime.
pub fn start(settings: &ServeSettings) -> Result<(Server, Identity), ServeError> {
    let core = build_core(settings)?;
    let identity = Identity::load_or_create(&settings.data_dir)?;
    let server = Server::bind(settings.bind, core, &identity)?;
    Ok((server, identity))
}
