//! The world as saved for a restart ([`SavedState`]), taken from and put back
//! into a [`ServerCore`]. Only the scene's own particles are saved: avatars
//! belong to sessions, and a restarted server has none (they stay parked).

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use quiver_physics::DVec3;

use super::ServerCore;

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

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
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
        hex(&hash.finalize())
    }
}

impl ServerCore {
    /// The world as it is now, for the state file.
    pub fn save_state(&self) -> SavedState {
        let particles = self.world.particles();
        let n = self.scene_particles;
        let to_array = |p: &DVec3| p.to_array();
        SavedState {
            format: STATE_FORMAT,
            scene_sha256: scene_digest(&self.scene_source),
            tick: self.tick,
            tick_hz: self.tick_hz,
            time: self.world.time(),
            steps: self.world.step_count(),
            positions: particles.positions()[..n].iter().map(to_array).collect(),
            previous: particles.previous_positions()[..n]
                .iter()
                .map(to_array)
                .collect(),
        }
    }

    /// Goes on from `saved` (before any client joined): the tick rate, the
    /// tick, the world's clock and every scene particle's motion, exactly.
    /// The configured rate stays this start's: when the saved rate is lower
    /// (an operator's or the adaptive rate's choice), the adaptive tick rate
    /// raises it back once ticks are calm, through `World::set_dt`.
    pub fn resume(&mut self, saved: &SavedState) -> Result<(), ResumeError> {
        if saved.format != STATE_FORMAT {
            return Err(ResumeError::Format {
                found: saved.format,
            });
        }
        let running = scene_digest(&self.scene_source);
        if saved.scene_sha256 != running {
            return Err(ResumeError::Scene {
                saved: hex(&saved.scene_sha256),
                running: hex(&running),
            });
        }
        if saved.positions.len() != self.scene_particles
            || saved.previous.len() != self.scene_particles
        {
            return Err(ResumeError::Particles {
                saved: saved.positions.len(),
                running: self.scene_particles,
            });
        }
        // The previous positions were taken at the saved rate's `dt`: set it
        // first, then put them back untouched.
        self.change_tick_rate(saved.tick_hz)
            .map_err(|_| ResumeError::TickRate(saved.tick_hz))?;
        let positions: Vec<DVec3> = saved.positions.iter().map(|&p| DVec3::from(p)).collect();
        let previous: Vec<DVec3> = saved.previous.iter().map(|&p| DVec3::from(p)).collect();
        self.world
            .restore_motion(&positions, &previous, saved.time, saved.steps)?;
        self.tick = saved.tick;
        self.next_snapshot_time = saved.time;
        Ok(())
    }
}
