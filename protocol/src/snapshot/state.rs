//! A snapshot's world state as it travels: quantised rigid-body poses and
//! free-particle positions, with velocities (for extrapolation and prediction).

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::quantize;

/// A rigid body's quantised pose.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct BodyState {
    pub id: u32,
    pub position: [i32; 3],
    pub orientation: [i16; 4],
    pub velocity: [i32; 3],
}

/// A free particle's quantised state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ParticleState {
    pub index: u32,
    pub position: [i32; 3],
    pub velocity: [i32; 3],
}

impl ParticleState {
    pub fn new(index: u32, position: DVec3, velocity: DVec3) -> Self {
        Self {
            index,
            position: quantize::position(position),
            velocity: quantize::velocity(velocity),
        }
    }
}

/// A snapshot's world state: bodies sorted by id, particles by index.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SnapshotBody {
    pub bodies: Vec<BodyState>,
    pub particles: Vec<ParticleState>,
}
