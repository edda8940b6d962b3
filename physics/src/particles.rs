//! Particles as structure-of-arrays: one array per attribute, indexed by [`ParticleId`].

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::error::{PhysicsError, finite_vec, in_range};

/// Largest coordinate magnitude the engine accepts (metres). Positions are f64, so
/// precision at this distance is still about 1e-7 m; the limit only stops absurd input.
pub const MAX_COORDINATE: f64 = 1.0e9;
/// Largest speed accepted as input (m/s).
pub const MAX_SPEED: f64 = 1.0e6;
/// Largest mass accepted (kg).
pub const MAX_MASS: f64 = 1.0e12;
/// Largest number of particles in one world.
pub const MAX_PARTICLES: usize = 1 << 24;

/// A stable handle to a particle: its index in the world's arrays.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct ParticleId(pub u32);

impl ParticleId {
    /// The index into the particle arrays.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// What a new particle is made of.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParticleDesc {
    pub position: DVec3,
    /// Mass in kg; 0 makes the particle immovable (infinite mass).
    pub mass: f64,
    pub velocity: DVec3,
    /// Collision radius in metres (also the clearance kept from planes).
    pub radius: f64,
    /// Linear drag coefficient in N·s/m (force = -drag · velocity).
    pub drag: f64,
}

impl ParticleDesc {
    /// A resting particle of `mass` kg at `position`, radius 0, no drag.
    pub fn new(position: DVec3, mass: f64) -> Self {
        Self {
            position,
            mass,
            velocity: DVec3::ZERO,
            radius: 0.0,
            drag: 0.0,
        }
    }

    pub fn with_velocity(mut self, velocity: DVec3) -> Self {
        self.velocity = velocity;
        self
    }

    pub fn with_radius(mut self, radius: f64) -> Self {
        self.radius = radius;
        self
    }

    pub fn with_drag(mut self, drag: f64) -> Self {
        self.drag = drag;
        self
    }

    /// Refuses NaN, infinity, negative mass or radius and absurd magnitudes.
    pub fn validate(&self) -> Result<(), PhysicsError> {
        finite_vec("particle position", self.position)?;
        if self.position.abs().max_element() > MAX_COORDINATE {
            return Err(PhysicsError::OutOfRange {
                what: "particle position",
                value: self.position.abs().max_element(),
                expected: "|coordinate| <= 1e9 m",
            });
        }
        finite_vec("particle velocity", self.velocity)?;
        in_range(
            "particle speed",
            self.velocity.length(),
            0.0,
            MAX_SPEED,
            "<= 1e6 m/s",
        )?;
        in_range(
            "particle mass",
            self.mass,
            0.0,
            MAX_MASS,
            "0 (immovable) to 1e12 kg",
        )?;
        in_range("particle radius", self.radius, 0.0, 1.0e6, "0 to 1e6 m")?;
        in_range("particle drag", self.drag, 0.0, 1.0e12, "0 to 1e12 N·s/m")?;
        Ok(())
    }
}

/// The particle state, one array per attribute. Velocity is implicit:
/// `(position - previous) / h` where `h` is the world's integration step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Particles {
    pub(crate) position: Vec<DVec3>,
    pub(crate) previous: Vec<DVec3>,
    pub(crate) inv_mass: Vec<f64>,
    pub(crate) radius: Vec<f64>,
    /// Present only when some particle has drag.
    pub(crate) drag: Option<Vec<f64>>,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.position.len()
    }

    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    pub fn positions(&self) -> &[DVec3] {
        &self.position
    }

    pub fn previous_positions(&self) -> &[DVec3] {
        &self.previous
    }

    pub fn inverse_masses(&self) -> &[f64] {
        &self.inv_mass
    }

    pub fn radii(&self) -> &[f64] {
        &self.radius
    }

    /// Checks that `id` names a particle of this set.
    pub fn check(&self, id: ParticleId) -> Result<usize, PhysicsError> {
        let index = id.index();
        if index < self.len() {
            Ok(index)
        } else {
            Err(PhysicsError::UnknownParticle {
                index: id.0,
                count: self.len(),
            })
        }
    }

    /// Appends a validated particle whose velocity `velocity` is encoded into the
    /// previous position for integration step `h` and acceleration `accel`.
    pub(crate) fn push(&mut self, desc: &ParticleDesc, h: f64, accel: DVec3) -> ParticleId {
        let index = self.len();
        let inv_mass = if desc.mass == 0.0 {
            0.0
        } else {
            1.0 / desc.mass
        };
        // (p - p_old) / h is the velocity half a step back, v - a h / 2; placing p_old
        // there makes free fall exact for constant acceleration.
        let previous = if inv_mass == 0.0 {
            desc.position
        } else {
            desc.position - desc.velocity * h + accel * (0.5 * h * h)
        };
        self.position.push(desc.position);
        self.previous.push(previous);
        self.inv_mass.push(inv_mass);
        self.radius.push(desc.radius);
        if desc.drag > 0.0 || self.drag.is_some() {
            let drag = self.drag.get_or_insert_with(|| vec![0.0; index]);
            drag.push(desc.drag);
        }
        ParticleId(index as u32)
    }
}
