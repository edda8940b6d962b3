//! What can stop a server from being built.

use quiver_protocol::ProtocolError;

use super::config::ConfigError;

/// Errors building a server.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("the world refused the avatars: {0}")]
    Physics(#[from] quiver_physics::PhysicsError),
    #[error(transparent)]
    Protocol(#[from] ProtocolError),
    #[error(
        "the scene is too large for clients: its Welcome (the scene's source and \
         description) takes {bytes} bytes, over the {limit} bytes a client accepts"
    )]
    SceneTooLarge { bytes: usize, limit: usize },
}
