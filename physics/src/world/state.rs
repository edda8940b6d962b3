//! Reading and nudging the state: positions, implicit velocities, impulses,
//! forces, energy.

use glam::DVec3;

use super::World;
use crate::error::{PhysicsError, finite_vec};
use crate::particles::{MAX_COORDINATE, MAX_SPEED, ParticleId};

/// The mechanical energy of a world (J). Kinetic energy uses the Verlet velocity
/// `(p - p_old) / h`; gravitational potential is `-m g·p`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energy {
    pub kinetic: f64,
    pub gravitational: f64,
    pub elastic: f64,
}

impl Energy {
    pub fn total(&self) -> f64 {
        self.kinetic + self.gravitational + self.elastic
    }
}

impl World {
    pub fn position(&self, id: ParticleId) -> Result<DVec3, PhysicsError> {
        Ok(self.particles.position[self.particles.check(id)?])
    }

    /// The Verlet velocity `(p - p_old) / h`: the mean velocity over the last
    /// (sub)step.
    pub fn velocity(&self, id: ParticleId) -> Result<DVec3, PhysicsError> {
        let i = self.particles.check(id)?;
        Ok((self.particles.position[i] - self.particles.previous[i]) / self.substep_dt())
    }

    /// All Verlet velocities, in particle order.
    pub fn velocities(&self) -> Vec<DVec3> {
        let inv_h = 1.0 / self.substep_dt();
        self.particles
            .position
            .iter()
            .zip(&self.particles.previous)
            .map(|(p, o)| (*p - *o) * inv_h)
            .collect()
    }

    /// Puts back saved motion (a server resuming from its state file): the
    /// first `positions.len()` particles get these positions and previous
    /// positions exactly, and the clock its time and step count. Refuses
    /// mismatched lengths, more particles than the world has, and values that
    /// are not finite or beyond 1e9 m.
    pub fn restore_motion(
        &mut self,
        positions: &[DVec3],
        previous: &[DVec3],
        time: f64,
        steps: u64,
    ) -> Result<(), PhysicsError> {
        if positions.len() != previous.len() || positions.len() > self.particles.len() {
            return Err(PhysicsError::OutOfRange {
                what: "restored particle count",
                value: positions.len() as f64,
                expected: "as many previous positions, at most the world's particles",
            });
        }
        for &p in positions.iter().chain(previous) {
            finite_vec("restored position", p)?;
            if p.abs().max_element() > MAX_COORDINATE {
                return Err(PhysicsError::OutOfRange {
                    what: "restored position",
                    value: p.abs().max_element(),
                    expected: "|coordinate| <= 1e9 m",
                });
            }
        }
        if !(time.is_finite() && time >= 0.0) {
            return Err(PhysicsError::OutOfRange {
                what: "restored time",
                value: time,
                expected: "a finite time >= 0 s",
            });
        }
        self.wake_all();
        self.particles.position[..positions.len()].copy_from_slice(positions);
        self.particles.previous[..previous.len()].copy_from_slice(previous);
        self.time = time;
        self.steps = steps;
        Ok(())
    }

    /// Sets a movable particle's velocity (shifts its previous position).
    pub fn set_velocity(&mut self, id: ParticleId, velocity: DVec3) -> Result<(), PhysicsError> {
        let i = self.particles.check(id)?;
        finite_vec("velocity", velocity)?;
        if velocity.length() > MAX_SPEED {
            return Err(PhysicsError::OutOfRange {
                what: "velocity",
                value: velocity.length(),
                expected: "<= 1e6 m/s",
            });
        }
        self.wake_index(i);
        if self.particles.inv_mass[i] > 0.0 {
            self.particles.previous[i] = self.particles.position[i] - velocity * self.substep_dt();
        }
        Ok(())
    }

    /// Changes a particle's mass (0 makes it immovable and stops it). The solve
    /// order and spring clamps are rebuilt before the next step.
    pub fn set_mass(&mut self, id: ParticleId, mass: f64) -> Result<(), PhysicsError> {
        let i = self.particles.check(id)?;
        crate::error::in_range(
            "particle mass",
            mass,
            0.0,
            crate::particles::MAX_MASS,
            "0 (immovable) to 1e12 kg",
        )?;
        self.wake_index(i);
        self.particles.inv_mass[i] = if mass == 0.0 { 0.0 } else { 1.0 / mass };
        if mass == 0.0 {
            self.particles.previous[i] = self.particles.position[i];
        }
        self.invalidate();
        Ok(())
    }

    /// Changes a particle's collision radius; 0 takes it out of collisions
    /// (and out of the broad phase) altogether. Collision state is rebuilt
    /// before the next step.
    pub fn set_radius(&mut self, id: ParticleId, radius: f64) -> Result<(), PhysicsError> {
        let i = self.particles.check(id)?;
        crate::error::in_range("particle radius", radius, 0.0, 1.0e6, "0 to 1e6 m")?;
        if self.particles.radius[i] != radius {
            self.wake_index(i);
            self.particles.radius[i] = radius;
            self.invalidate();
        }
        Ok(())
    }

    /// Moves a particle to `position`, keeping its velocity.
    pub fn teleport(&mut self, id: ParticleId, position: DVec3) -> Result<(), PhysicsError> {
        let i = self.particles.check(id)?;
        finite_vec("position", position)?;
        if position.abs().max_element() > MAX_COORDINATE {
            return Err(PhysicsError::OutOfRange {
                what: "position",
                value: position.abs().max_element(),
                expected: "|coordinate| <= 1e9 m",
            });
        }
        let offset = position - self.particles.position[i];
        self.particles.position[i] = position;
        self.particles.previous[i] += offset;
        self.wake_moved(i);
        Ok(())
    }

    /// An impulse `J` (N·s): the velocity changes at once by `J / m`, done by
    /// shifting the previous position (the seed's model of an impact).
    pub fn apply_impulse(&mut self, id: ParticleId, impulse: DVec3) -> Result<(), PhysicsError> {
        let i = self.particles.check(id)?;
        finite_vec("impulse", impulse)?;
        let dv = impulse * self.particles.inv_mass[i];
        if dv.length() > MAX_SPEED {
            return Err(PhysicsError::OutOfRange {
                what: "velocity change from impulse",
                value: dv.length(),
                expected: "<= 1e6 m/s",
            });
        }
        let h = self.substep_dt();
        self.wake_index(i);
        self.particles.previous[i] -= dv * h;
        Ok(())
    }

    /// Adds a force (N) acting during the next step only.
    pub fn apply_force(&mut self, id: ParticleId, force: DVec3) -> Result<(), PhysicsError> {
        let i = self.particles.check(id)?;
        finite_vec("force", force)?;
        if force.length() > 1.0e15 {
            return Err(PhysicsError::OutOfRange {
                what: "force",
                value: force.length(),
                expected: "<= 1e15 N",
            });
        }
        let count = self.particles.len();
        self.wake_index(i);
        let forces = self
            .external_force
            .get_or_insert_with(|| vec![DVec3::ZERO; count]);
        forces[i] += force;
        Ok(())
    }

    /// The world's mechanical energy now.
    pub fn energy(&self) -> Energy {
        let inv_h = 1.0 / self.substep_dt();
        let g = self.settings.gravity;
        let mut energy = Energy::default();
        for ((p, o), &w) in self
            .particles
            .position
            .iter()
            .zip(&self.particles.previous)
            .zip(&self.particles.inv_mass)
        {
            if w > 0.0 {
                let m = 1.0 / w;
                let v = (*p - *o) * inv_h;
                energy.kinetic += 0.5 * m * v.length_squared();
                energy.gravitational -= m * g.dot(*p);
            }
        }
        if let Some(springs) = &self.springs {
            energy.elastic = springs.potential_energy(&self.particles.position);
        }
        energy
    }
}
