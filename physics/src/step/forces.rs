//! Stage 1: accelerations from gravity, external forces and springs.
//!
//! When a world has neither springs nor external forces, gravity is the whole
//! acceleration and this stage writes nothing: integration adds `g` directly.

use glam::DVec3;
use rayon::prelude::*;

use crate::particles::Particles;
use crate::springs::SpringSet;

/// From this many particles the external forces are added on the rayon
/// pool, in chunks of at least [`CHUNK`]; springs, which push both their
/// ends, are summed in one loop (their order is part of the bits).
const PARALLEL_FROM: usize = 8192;
const CHUNK: usize = 2048;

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
        let add = |(a, f, w): (&mut DVec3, &DVec3, &f64)| *a += *f * *w;
        if accel.len() >= PARALLEL_FROM {
            // Each particle's own sum: the bits of one loop, in chunks.
            (accel.par_iter_mut())
                .zip(forces)
                .zip(&particles.inv_mass)
                .with_min_len(CHUNK)
                .for_each(|((a, f), w)| add((a, f, w)));
        } else {
            (accel.iter_mut().zip(forces).zip(&particles.inv_mass))
                .for_each(|((a, f), w)| add((a, f, w)));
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
