//! How long the scene can be predicted at all: the reference run again with
//! every movable particle nudged by [`NUDGE`] (1e-9 m, each in its own fixed
//! direction), and the growth of the distance between the two.
//!
//! A swinging or chaotic scene amplifies any difference, a setting's error
//! and the reference's own alike, until it is as large as the motion; past
//! that an end-of-run distance measures a phase that wraps or which way a pile
//! fell, not the setting. So a setting is scored by its error averaged over
//! the horizon: from the start until the nudge has grown to
//! [`HORIZON_FRACTION`] of the scene's size (the diagonal of the reference's
//! bounds), or over the whole run when it never does. The growth is also
//! fitted as `d(t) = d0 e^(t / τ)` (least squares on `ln d` over the samples
//! between 10× the nudge and the horizon) and the e-folding time `τ` reported:
//! rope-bridge's is about half a second, a pendulum's nudge grows only
//! linearly (a long fitted `τ`).

use quiver_physics::{DVec3, ParticleId, World};

use super::metrics::position_error;

/// The size of the nudge (m).
pub const NUDGE: f64 = 1e-9;

/// The share of the scene's size the nudge may reach within the horizon.
pub const HORIZON_FRACTION: f64 = 1e-4;

/// Moves every movable particle by [`NUDGE`] along a direction of its own
/// (fixed, spread over the sphere), keeping its velocity.
pub fn nudge(world: &mut World) -> anyhow::Result<()> {
    let count = world.particle_count();
    for i in 0..count {
        if world.particles().inverse_masses()[i] <= 0.0 {
            continue;
        }
        let id = ParticleId(i as u32);
        let p = world.position(id)?;
        world.teleport(id, p + direction(i) * NUDGE)?;
    }
    Ok(())
}

/// A unit vector per index: the golden-angle spiral over the sphere.
fn direction(i: usize) -> DVec3 {
    let golden = std::f64::consts::PI * (3.0 - 5.0f64.sqrt());
    let k = (i % 1024) as f64;
    let z = 1.0 - (2.0 * k + 1.0) / 1024.0;
    let r = (1.0 - z * z).sqrt();
    let a = golden * k;
    DVec3::new(r * a.cos(), r * a.sin(), z)
}

/// What the nudge showed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Horizon {
    /// The end of the horizon (s): when the nudge reached the threshold, or
    /// the end of the run.
    pub time: f64,
    /// Whether the nudge reached the threshold within the run.
    pub reached: bool,
    /// The distance the nudge may grow to (m).
    pub threshold: f64,
    /// The fitted e-folding time of the nudge's growth (s); `None` when it did
    /// not grow or too few samples lie in the fitted range.
    pub e_folding: Option<f64>,
    /// Samples after the start within the horizon.
    pub samples: usize,
}

impl Horizon {
    /// From the reference's and the nudged run's samples (every `period` s),
    /// for a scene of `size` (m).
    pub fn measure(
        reference: &[Vec<DVec3>],
        nudged: &[Vec<DVec3>],
        period: f64,
        size: f64,
    ) -> Horizon {
        let threshold = HORIZON_FRACTION * size;
        let count = reference.len().min(nudged.len());
        let distance: Vec<f64> = (0..count)
            .map(|j| position_error(&reference[j], &nudged[j]).0)
            .collect();
        let crossing = (1..count).find(|&j| !(distance[j] <= threshold));
        let last = crossing.unwrap_or(count.saturating_sub(1));
        let fit: Vec<(f64, f64)> = (1..=last)
            .filter(|&j| distance[j] > 10.0 * NUDGE && distance[j].is_finite())
            .map(|j| (j as f64 * period, distance[j].ln()))
            .collect();
        Horizon {
            time: last as f64 * period,
            reached: crossing.is_some(),
            threshold,
            e_folding: growth_rate(&fit).filter(|r| *r > 0.0).map(|r| 1.0 / r),
            samples: last,
        }
    }
}

/// The least-squares slope of `y` against `t`; `None` below three points.
fn growth_rate(points: &[(f64, f64)]) -> Option<f64> {
    if points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let (mt, my) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (t, y)| (a + t / n, b + y / n));
    let (sty, stt) = points.iter().fold((0.0, 0.0), |(a, b), (t, y)| {
        (a + (t - mt) * (y - my), b + (t - mt) * (t - mt))
    });
    (stt > 0.0).then(|| sty / stt)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn runs(distance: impl Fn(f64) -> f64, samples: usize, period: f64) -> Vec<Vec<DVec3>> {
        (0..samples)
            .map(|j| vec![DVec3::new(distance(j as f64 * period), 0.0, 0.0)])
            .collect()
    }

    #[test]
    fn an_exponential_growth_is_fitted_and_its_crossing_found() {
        let period = 0.05;
        let tau = 0.4;
        let reference = runs(|_| 0.0, 201, period);
        let nudged = runs(|t| NUDGE * (t / tau).exp(), 201, period);
        let h = Horizon::measure(&reference, &nudged, period, 10.0);
        assert!(h.reached);
        // 1e-9 e^(t/0.4) = 1e-3 at t = 0.4 ln 1e6 = 5.53 s: the first sample past it is 5.55 s.
        assert!((h.time - 5.55).abs() < 1e-9, "{h:?}");
        let fitted = h.e_folding.expect("it grows");
        assert!((fitted - tau).abs() < 1e-9, "{fitted}");
    }

    #[test]
    fn a_nudge_that_stays_small_gives_the_whole_run() {
        let period = 0.1;
        let reference = runs(|_| 1.0, 51, period);
        let nudged = runs(|t| 1.0 + NUDGE * (1.0 + t), 51, period);
        let h = Horizon::measure(&reference, &nudged, period, 1.0);
        assert!(!h.reached);
        assert_eq!(h.samples, 50);
        assert!((h.time - 5.0).abs() < 1e-12);
    }

    #[test]
    fn directions_are_unit_and_differ() {
        for i in 0..2000 {
            assert!((direction(i).length() - 1.0).abs() < 1e-12);
        }
        assert!((direction(0) - direction(1)).length() > 0.1);
    }
}
