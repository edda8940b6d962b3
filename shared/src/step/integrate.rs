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

/// Advances every movable particle by one Verlet step of length `h`.
/// `accel` is per particle, or `None` for gravity alone.
pub fn verlet(
    particles: &mut Particles,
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
    let uniform = gravity * h2;
    for i in 0..position.len() {
        let now = position[i];
        if inv_mass[i] == 0.0 {
            previous[i] = now;
            continue;
        }
        let mut c = keep;
        if let Some(drag) = drag.as_deref()
            && drag[i] > 0.0
        {
            c *= (-drag[i] * inv_mass[i] * h).exp();
        }
        let pull = match accel {
            Some(a) => a[i] * h2,
            None => uniform,
        };
        position[i] = now + (now - previous[i]) * c + pull;
        previous[i] = now;
    }
}
