//! The world as saved for a restart ([`SavedState`]): taken from and put
//! back into the [`Simulation`](super::simulation::Simulation) by
//! [`ServerCore::save_state`](super::ServerCore::save_state) and
//! [`ServerCore::resume`](super::ServerCore::resume). Only the scene's own
//! particles are saved: avatars belong to sessions, and a restarted server
//! has none (they stay parked).

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// Bumped when the layout of [`SavedState`] changes.
pub const STATE_FORMAT: u32 = 1;

/// Everything a restarted server needs to go on where it stopped.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SavedState {
    pub format: u32,
    /// SHA-256 of the scene's TOML source: a file from another scene is refused.
    pub scene_sha256: [u8; 32],
    pub tick: u64,
    /// The tick rate in force (the world's `dt` is its inverse).
    pub tick_hz: u32,
    /// The world's simulated time and step count.
    pub time: f64,
    pub steps: u64,
    /// The scene's particles (avatars excluded): positions and previous
    /// positions, so that every Verlet velocity survives.
    pub positions: Vec<[f64; 3]>,
    pub previous: Vec<[f64; 3]>,
}

/// Why a saved state does not fit this server.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ResumeError {
    #[error("it is format {found}; this server reads format {STATE_FORMAT}")]
    Format { found: u32 },
    #[error(
        "it was saved from another scene (scene sha256 {saved}, this server's is {running}); \
         start with that scene or remove the file"
    )]
    Scene { saved: String, running: String },
    #[error("it holds {saved} particles; this scene has {running}")]
    Particles { saved: usize, running: usize },
    #[error("its tick rate {0} Hz is not in 1..=1000")]
    TickRate(u32),
    #[error("the world refused it: {0}")]
    World(#[from] quiver_physics::PhysicsError),
}

/// The SHA-256 of a scene's source, as saved.
pub fn scene_digest(source: &str) -> [u8; 32] {
    Sha256::digest(source.as_bytes()).into()
}

impl SavedState {
    /// A digest of every saved value's bits, to compare two states at a glance.
    pub fn digest(&self) -> String {
        let mut hash = Sha256::new();
        hash.update(self.format.to_le_bytes());
        hash.update(self.scene_sha256);
        hash.update(self.tick.to_le_bytes());
        hash.update(self.tick_hz.to_le_bytes());
        hash.update(self.time.to_bits().to_le_bytes());
        hash.update(self.steps.to_le_bytes());
        for p in self.positions.iter().chain(&self.previous) {
            for c in p {
                hash.update(c.to_bits().to_le_bytes());
            }
        }
        hex::encode(hash.finalize())
    }

    /// Whether this state fits a server running `scene_source`, whose scene
    /// has `scene_particles` particles.
    pub fn check(&self, scene_source: &str, scene_particles: usize) -> Result<(), ResumeError> {
        if self.format != STATE_FORMAT {
            return Err(ResumeError::Format { found: self.format });
        }
        let running = scene_digest(scene_source);
        if self.scene_sha256 != running {
            return Err(ResumeError::Scene {
                saved: hex::encode(self.scene_sha256),
                running: hex::encode(running),
            });
        }
        if self.positions.len() != scene_particles || self.previous.len() != scene_particles {
            return Err(ResumeError::Particles {
                saved: self.positions.len(),
                running: scene_particles,
            });
        }
        Ok(())
    }
}
