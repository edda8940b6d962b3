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
use rayon::prelude::*;

use crate::particles::Particles;

/// The per-step velocity factor for damping `damping` (fraction lost per second).
pub fn velocity_factor(damping: f64, h: f64) -> f64 {
    (1.0 - damping).powf(h)
}

/// From this many particles a step over all of them runs in chunks of
/// [`CHUNK`] on the rayon pool: each particle's step reads and writes only
/// its own, so the bits are those of one loop. Below it a dispatch costs
/// more than the loop (a Verlet step is a few nanoseconds a particle).
const PARALLEL_FROM: usize = 8192;
const CHUNK: usize = 2048;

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
    let Particles {
        position,
        previous,
        inv_mass,
        drag,
        ..
    } = particles;
    let drag = drag.as_deref();
    let step = Step { h, keep, gravity };
    match only {
        Some(list) => {
            let some = list.iter().map(|&i| i as usize);
            let all = Slices::whole(position, previous, inv_mass, drag, accel);
            verlet_over(all, some, step);
        }
        None if position.len() >= PARALLEL_FROM => {
            (position.par_chunks_mut(CHUNK))
                .zip(previous.par_chunks_mut(CHUNK))
                .enumerate()
                .for_each(|(k, (position, previous))| {
                    let len = position.len();
                    let slices = Slices {
                        position,
                        previous,
                        inv_mass: &inv_mass[k * CHUNK..k * CHUNK + len],
                        drag: chunk(drag, k),
                        accel: chunk(accel, k),
                    };
                    verlet_over(slices, 0..len, step);
                });
        }
        None => {
            let every = 0..position.len();
            let all = Slices::whole(position, previous, inv_mass, drag, accel);
            verlet_over(all, every, step);
        }
    }
}

/// Chunk `k` of `slice` ([`CHUNK`] long but for the last).
fn chunk<T>(slice: Option<&[T]>, k: usize) -> Option<&[T]> {
    slice.map(|s| &s[k * CHUNK..((k + 1) * CHUNK).min(s.len())])
}

/// The step's constants.
#[derive(Clone, Copy)]
struct Step {
    h: f64,
    keep: f64,
    gravity: DVec3,
}

/// The particles' arrays a Verlet step reads and writes (all of them, or
/// one chunk of each).
struct Slices<'a> {
    position: &'a mut [DVec3],
    previous: &'a mut [DVec3],
    inv_mass: &'a [f64],
    drag: Option<&'a [f64]>,
    accel: Option<&'a [DVec3]>,
}

impl<'a> Slices<'a> {
    fn whole(
        position: &'a mut [DVec3],
        previous: &'a mut [DVec3],
        inv_mass: &'a [f64],
        drag: Option<&'a [f64]>,
        accel: Option<&'a [DVec3]>,
    ) -> Self {
        Self {
            position,
            previous,
            inv_mass,
            drag,
            accel,
        }
    }
}

#[inline(always)]
fn verlet_over(slices: Slices<'_>, indices: impl Iterator<Item = usize>, step: Step) {
    let Step { h, keep, gravity } = step;
    let h2 = h * h;
    let Slices {
        position,
        previous,
        inv_mass,
        drag,
        accel,
    } = slices;
    let uniform = gravity * h2;
    let with_drag = |drag: &[f64], i: usize| {
        if drag[i] > 0.0 {
            keep * (-drag[i] * inv_mass[i] * h).exp()
        } else {
            keep
        }
    };
    match (drag, accel) {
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
