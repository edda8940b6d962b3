//! Stage 1: accelerations from gravity, external forces and springs.
//!
//! When a world has neither springs nor external forces, gravity is the whole
//! acceleration and this stage writes nothing: integration adds `g` directly.

use glam::DVec3;

use crate::particles::Particles;
use crate::springs::SpringSet;

/// Fills `accel` with every movable particle's acceleration and returns true, or
/// returns false (leaving `accel` untouched) when gravity is all there is.
/// (That test is inlined into the step; the filling is not.)
#[inline]
pub fn accumulate(
    particles: &Particles,
    gravity: DVec3,
    external: Option<&[DVec3]>,
    springs: Option<&SpringSet>,
    h: f64,
    accel: &mut Vec<DVec3>,
) -> bool {
    if external.is_none() && springs.is_none_or(|s| s.is_empty()) {
        return false;
    }
    fill(particles, gravity, external, springs, h, accel);
    true
}

#[inline(never)]
fn fill(
    particles: &Particles,
    gravity: DVec3,
    external: Option<&[DVec3]>,
    springs: Option<&SpringSet>,
    h: f64,
    accel: &mut Vec<DVec3>,
) {
    accel.clear();
    accel.resize(particles.len(), gravity);
    if let Some(forces) = external {
        for ((a, f), w) in accel.iter_mut().zip(forces).zip(&particles.inv_mass) {
            *a += *f * *w;
        }
    }
    if let Some(springs) = springs {
        springs.accumulate(
            &particles.position,
            &particles.previous,
            &particles.inv_mass,
            h,
            accel,
        );
    }
}
