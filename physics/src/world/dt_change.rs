//! Changing the integration step `h` (a new `dt`, or new substeps) in the
//! middle of a run.
//!
//! Verlet carries the motion as `(p_now, p_old)` one step `h` apart, so a new
//! step `h'` needs a new `p_old'`. Under a constant acceleration `a` the exact
//! trajectory through the two positions has the velocity
//! `v = (p_now - p_old) / h + a h / 2` at `p_now`, and Verlet at `h'` goes on
//! along it exactly when `p_old'` is that trajectory's position `h'` earlier,
//! `p_now - v h' + a h'² / 2`:
//!
//! ```text
//! p_old' = p_now - (p_now - p_old) h'/h  +  a h' (h' - h) / 2
//! ```
//!
//! The first part is the seed's correction (`p_now (h - h')/h + p_old h'/h`,
//! written with one subtraction of nearby values): it keeps the mean velocity
//! of the last step, `(p_now - p_old) / h`, which under `a` is the velocity
//! half a step back, so on its own each change adds `a (h' - h) / 2` to the
//! velocity (0.74 m/s under gravity at 60 → 6 Hz). The second part
//! ([`DtCorrection::Trajectory`], the default) removes that error: free fall is
//! exact across any schedule of changes. [`DtCorrection::Seed`] keeps the
//! seed's formula alone.
//!
//! `a` is what the integrator applied in the last substep: gravity, or the
//! forces stage's buffer when there were external forces or springs. Pushes of
//! constraints and contacts are not in it, so a particle resting on the floor
//! (true acceleration 0) has its history resampled as if falling; the next
//! solve takes that back, as it takes back every step's fall. With damping
//! the trajectory is not a parabola and the term is exact only to `O(d h)`.

use glam::DVec3;

use super::World;
use crate::error::PhysicsError;
use crate::particles::{ParticleId, Particles};
use crate::settings::{DtCorrection, SolverSettings, validate_dt};

/// The acceleration the integrator applied in the last substep.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Applied {
    /// The same for every particle: gravity alone.
    Uniform(DVec3),
    /// Per particle, in the forces stage's buffer (`World::accel`).
    PerParticle,
}

impl World {
    /// Changes the step. Positions stay; every previous position is rewritten
    /// as the settings' [`DtCorrection`] says, so that the motion goes on.
    pub fn set_dt(&mut self, dt: f64) -> Result<(), PhysicsError> {
        validate_dt(dt)?;
        let old_h = self.substep_dt();
        self.dt = dt;
        self.rescale_history(old_h, self.substep_dt());
        Ok(())
    }

    /// How later changes of step rewrite the history (the module doc); the
    /// motion so far is not touched.
    pub fn set_dt_correction(&mut self, correction: DtCorrection) {
        self.settings.dt_correction = correction;
    }

    /// Changes iterations, tolerance, substeps, solver or order. A change of
    /// substeps changes `h` and goes through the same correction as [`World::set_dt`].
    pub fn set_solver(&mut self, solver: SolverSettings) -> Result<(), PhysicsError> {
        solver.validate()?;
        let old_h = self.substep_dt();
        let reorder = solver.order != self.settings.solver.order;
        self.settings.solver = solver;
        self.rescale_history(old_h, self.substep_dt());
        if reorder {
            self.invalidate();
        }
        Ok(())
    }

    /// The velocity at this instant as the integrator sees it: the mean
    /// velocity of the last substep ([`World::velocity`]) carried half a
    /// substep on by the acceleration the integrator applied, `v + a h / 2`.
    /// Exact in free flight and what a change of step keeps; a particle held
    /// by a constraint reads `a h / 2` more than it moves (the constraint's
    /// push is not in `a`). Immovable particles read zero.
    pub fn velocity_now(&self, id: ParticleId) -> Result<DVec3, PhysicsError> {
        let i = self.particles.check(id)?;
        Ok(self.velocity_now_of(i))
    }

    /// [`World::velocity_now`] of every particle, in particle order.
    pub fn velocities_now(&self) -> Vec<DVec3> {
        (0..self.particles.len())
            .map(|i| self.velocity_now_of(i))
            .collect()
    }

    fn velocity_now_of(&self, i: usize) -> DVec3 {
        let Particles {
            position,
            previous,
            inv_mass,
            ..
        } = &self.particles;
        if inv_mass[i] == 0.0 {
            return DVec3::ZERO;
        }
        let h = self.substep_dt();
        (position[i] - previous[i]) / h + self.applied_to(i) * (0.5 * h)
    }

    /// What the integrator applied to particle `i` in the last substep (gravity
    /// for a particle added since, whose history was made with gravity).
    fn applied_to(&self, i: usize) -> DVec3 {
        match self.applied {
            Applied::Uniform(a) => a,
            Applied::PerParticle => self.accel.get(i).copied().unwrap_or(self.settings.gravity),
        }
    }

    /// Rewrites every movable particle's previous position for the step
    /// `new_h` (the module doc's formula).
    fn rescale_history(&mut self, old_h: f64, new_h: f64) {
        if old_h == new_h {
            return;
        }
        let ratio = new_h / old_h;
        let second_order = match self.settings.dt_correction {
            DtCorrection::Trajectory => 0.5 * new_h * (new_h - old_h),
            DtCorrection::Seed => 0.0,
        };
        for i in 0..self.particles.len() {
            if self.particles.inv_mass[i] == 0.0 {
                continue;
            }
            let now = self.particles.position[i];
            let old = self.particles.previous[i];
            let mut rescaled = now - (now - old) * ratio;
            if second_order != 0.0 {
                rescaled += self.applied_to(i) * second_order;
            }
            self.particles.previous[i] = rescaled;
        }
        // Spring clamps depend on h.
        self.prepared = false;
    }
}
