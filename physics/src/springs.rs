//! Soft springs: forces, applied before integration (the seed's "SOFT"
//! constraint), which can share particles with hard constraints in one object.
//!
//! Force on `a` (opposite on `b`): `F = -(k (|d| - L) + c (v_a - v_b)·n) n` with
//! `d = p_a - p_b`, `n = d / |d|`, velocities from Verlet, `(p - p_old) / h`.
//!
//! Stability: explicit Verlet on a spring network is stable while `ω h < 2` for
//! the network's highest frequency `ω`, and its energy error grows as `ω h`
//! approaches that. The engine clamps every spring to **`ω h <= 1`**: by
//! Gershgorin's theorem the largest eigenvalue of `M⁻¹K` is at most
//! `max_i 2 w_i Σ_j k_ij`, so each particle gets the factor
//! `min(1, 1 / (2 w_i Σ_j k_ij h²))` and each spring the smaller factor of its
//! two ends. Scaling only lowers every sum, so the bound then holds for all
//! particles. Damping is clamped the same way to `2 w_i Σ_j c_ij h <= 1`, so it
//! can remove at most the relative velocity it sees, never reverse it. A spring
//! therefore softens at a coarse step instead of exploding or gaining energy;
//! [`SpringSet::clamped`] counts how many are softened at the current step.

use glam::DVec3;

use crate::math::DIRECTION_EPSILON;

/// A stable handle to a spring.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SpringId(pub u32);

/// What a new spring is made of.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpringDesc {
    pub a: crate::ParticleId,
    pub b: crate::ParticleId,
    /// N/m.
    pub stiffness: f64,
    /// N·s/m, along the spring.
    pub damping: f64,
    /// Rest length; `None` takes the current distance.
    pub length: Option<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Spring {
    pub a: u32,
    pub b: u32,
    pub stiffness: f64,
    pub damping: f64,
    pub length: f64,
}

/// The springs of a world and their stiffness and damping after clamping.
#[derive(Debug, Default)]
pub struct SpringSet {
    pub(crate) springs: Vec<Spring>,
    /// `(stiffness, damping)` actually applied at the current step size.
    effective: Vec<(f64, f64)>,
    clamped: usize,
}

impl SpringSet {
    pub fn len(&self) -> usize {
        self.springs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.springs.is_empty()
    }

    /// How many springs are softened at the current step.
    pub fn clamped(&self) -> usize {
        self.clamped
    }

    /// `(stiffness, damping)` applied to spring `index` at the current step.
    pub fn effective(&self, index: usize) -> (f64, f64) {
        self.effective[index]
    }

    /// Recomputes the clamped coefficients for step `h`.
    pub(crate) fn prepare(&mut self, inv_mass: &[f64], h: f64) {
        let mut stiffness_sum = vec![0.0f64; inv_mass.len()];
        let mut damping_sum = vec![0.0f64; inv_mass.len()];
        for s in &self.springs {
            for p in [s.a as usize, s.b as usize] {
                stiffness_sum[p] += s.stiffness;
                damping_sum[p] += s.damping;
            }
        }
        let stiffness_factor = |p: usize| {
            let bound = 2.0 * inv_mass[p] * stiffness_sum[p] * h * h;
            if bound > 1.0 { 1.0 / bound } else { 1.0 }
        };
        let damping_factor = |p: usize| {
            let bound = 2.0 * inv_mass[p] * damping_sum[p] * h;
            if bound > 1.0 { 1.0 / bound } else { 1.0 }
        };
        self.clamped = 0;
        self.effective = self
            .springs
            .iter()
            .map(|s| {
                let (a, b) = (s.a as usize, s.b as usize);
                let k = stiffness_factor(a).min(stiffness_factor(b));
                let c = damping_factor(a).min(damping_factor(b));
                if k < 1.0 || c < 1.0 {
                    self.clamped += 1;
                }
                (s.stiffness * k, s.damping * c)
            })
            .collect();
    }

    /// Adds every spring's acceleration (`F w`) to `accel`.
    pub(crate) fn accumulate(
        &self,
        pos: &[DVec3],
        prev: &[DVec3],
        inv_mass: &[f64],
        h: f64,
        accel: &mut [DVec3],
    ) {
        let inv_h = 1.0 / h;
        for (s, &(k, c)) in self.springs.iter().zip(&self.effective) {
            let (a, b) = (s.a as usize, s.b as usize);
            let d = pos[a] - pos[b];
            let length = d.length();
            if length <= DIRECTION_EPSILON {
                continue; // no direction to push along; a rod or contact will separate them
            }
            let n = d / length;
            let relative_velocity = ((pos[a] - prev[a]) - (pos[b] - prev[b])) * inv_h;
            let magnitude = -k * (length - s.length) - c * relative_velocity.dot(n);
            let force = n * magnitude;
            accel[a] += force * inv_mass[a];
            accel[b] -= force * inv_mass[b];
        }
    }

    /// Elastic energy stored in the springs at their effective stiffness (J).
    pub(crate) fn potential_energy(&self, pos: &[DVec3]) -> f64 {
        self.springs
            .iter()
            .zip(&self.effective)
            .map(|(s, &(k, _))| {
                let stretch = (pos[s.a as usize] - pos[s.b as usize]).length() - s.length;
                0.5 * k * stretch * stretch
            })
            .sum()
    }
}
