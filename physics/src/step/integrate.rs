//! Stage 2: Verlet integration with the seed's implicit damping,
//! `p_next = (1 + c) p_now - c p_old + h² a`, written as
//! `p_next = p_now + c (p_now - p_old) + h² a` (the same value, without the
//! cancellation of two large terms far from the origin).
//!
//! `c` is the velocity kept per step: the scene's damping is the fraction of
//! velocity lost per second, `d`, so `c = (1 - d)^h` and after one second of any
//! number of steps the velocity has been multiplied by `1 - d`. Linear drag
//! (`F = -k v`) is folded in the same way, exactly: `c_i = c · exp(-k_i w_i h)`.
//! Immovable particles (`w = 0`) do not move and keep zero velocity.

use glam::DVec3;

use crate::particles::Particles;

/// The per-step velocity factor for damping `damping` (fraction lost per second).
pub fn velocity_factor(damping: f64, h: f64) -> f64 {
    (1.0 - damping).powf(h)
}

/// Advances every movable particle by one Verlet step of length `h`, or
/// only those of `only` (the awake ones, when some sleep).
/// `accel` is per particle, or `None` for gravity alone. Whether there is drag
/// or a per-particle acceleration is decided once a step, not once a particle:
/// a world without them runs a loop with neither.
pub fn verlet(
    particles: &mut Particles,
    h: f64,
    keep: f64,
    gravity: DVec3,
    accel: Option<&[DVec3]>,
    only: Option<&[u32]>,
) {
    match only {
        None => {
            let all = 0..particles.len();
            verlet_over(particles, all, h, keep, gravity, accel);
        }
        Some(list) => {
            let some = list.iter().map(|&i| i as usize);
            verlet_over(particles, some, h, keep, gravity, accel);
        }
    }
}

#[inline(always)]
fn verlet_over(
    particles: &mut Particles,
    indices: impl Iterator<Item = usize>,
    h: f64,
    keep: f64,
    gravity: DVec3,
    accel: Option<&[DVec3]>,
) {
    let h2 = h * h;
    let Particles {
        position,
        previous,
        inv_mass,
        drag,
        ..
    } = particles;
    let inv_mass: &[f64] = inv_mass;
    let uniform = gravity * h2;
    let with_drag = |drag: &[f64], i: usize| {
        if drag[i] > 0.0 {
            keep * (-drag[i] * inv_mass[i] * h).exp()
        } else {
            keep
        }
    };
    let (position, previous) = (&mut position[..], &mut previous[..]);
    match (drag.as_deref(), accel) {
        (None, None) => advance(indices, position, previous, inv_mass, |_| keep, |_| uniform),
        (None, Some(a)) => advance(
            indices,
            position,
            previous,
            inv_mass,
            |_| keep,
            |i| a[i] * h2,
        ),
        (Some(d), None) => advance(
            indices,
            position,
            previous,
            inv_mass,
            |i| with_drag(d, i),
            |_| uniform,
        ),
        (Some(d), Some(a)) => advance(
            indices,
            position,
            previous,
            inv_mass,
            |i| with_drag(d, i),
            |i| a[i] * h2,
        ),
    }
}

/// `p_next = p_now + c_i (p_now - p_old) + pull_i` for every movable particle
/// of `indices`.
#[inline(always)]
fn advance(
    indices: impl Iterator<Item = usize>,
    position: &mut [DVec3],
    previous: &mut [DVec3],
    inv_mass: &[f64],
    keep: impl Fn(usize) -> f64,
    pull: impl Fn(usize) -> DVec3,
) {
    for i in indices {
        let now = position[i];
        if inv_mass[i] == 0.0 {
            previous[i] = now;
            continue;
        }
        position[i] = now + (now - previous[i]) * keep(i) + pull(i);
        previous[i] = now;
    }
}
