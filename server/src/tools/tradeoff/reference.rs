//! The reference run a setting is compared with: the same scene at a very
//! small step (one substep) and many Gauss-Seidel iterations, positions in
//! f64 like every run. Run once per end time and kept for the invocation.
//!
//! Two more runs check it ([`ReferenceCache::check`]): the reference nudged
//! (the predictability [`Horizon`]), and the reference at twice its step, the
//! same iterations. For a method that converges (first order in `h` here) the
//! two rates' distance is about the coarser one's error and at least the
//! reference's own, so it is taken as the reference's error: a setting
//! closer to the reference than that is `unresolved`, its true error unknown.
//! Both distances are averaged over the horizon, like the settings' errors.

use std::time::{Duration, Instant};

use quiver_physics::SolverKind;
use quiver_scene::Scene;

use super::grid::Setting;
use super::horizon::{self, Horizon};
use super::measure::{self, Trajectory};
use super::metrics;

/// The reference's step and iterations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceConfig {
    /// The largest step the reference may take (s); each run uses the largest
    /// step at most this that lands exactly on its end time.
    pub dt: f64,
    pub iterations: u32,
}

impl ReferenceConfig {
    /// The setting and step count that reach `end` exactly.
    pub fn setting_to(&self, end: f64) -> (Setting, u64) {
        let steps = ((end / self.dt) - 1e-9).ceil().max(1.0) as u64;
        let setting = Setting {
            dt: end / steps as f64,
            substeps: 1,
            iterations: self.iterations,
            solver: SolverKind::GaussSeidel,
            tolerance: 0.0,
        };
        (setting, steps)
    }
}

/// A reference trajectory and what it cost to make.
#[derive(Clone, Debug)]
pub struct Reference {
    pub setting: Setting,
    pub trajectory: Trajectory,
    pub wall: Duration,
}

/// What the nudged and the coarser reference showed.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceCheck {
    pub horizon: Horizon,
    /// The scene's size: the diagonal of the reference's bounds (m).
    pub size: f64,
    /// The coarser reference's setting.
    pub coarse: Setting,
    /// Its distance from the reference averaged over the horizon (m): the
    /// reference's own error.
    pub own_error: f64,
    /// RMS and largest distance of their end positions (m).
    pub end_distance: (f64, f64),
    pub wall: Duration,
}

/// References by end time, made on first use.
#[derive(Debug)]
pub struct ReferenceCache<'a> {
    scene: &'a Scene,
    config: ReferenceConfig,
    /// Seconds between position samples, in every run.
    period: f64,
    runs: Vec<(f64, Reference)>,
}

impl<'a> ReferenceCache<'a> {
    pub fn new(scene: &'a Scene, config: ReferenceConfig, period: f64) -> Self {
        Self {
            scene,
            config,
            period,
            runs: Vec::new(),
        }
    }

    pub fn config(&self) -> ReferenceConfig {
        self.config
    }

    pub fn period(&self) -> f64 {
        self.period
    }

    /// The reference that ends at `end` (s), run now if no earlier call made it.
    pub fn get(&mut self, end: f64) -> anyhow::Result<&Reference> {
        let found = self
            .runs
            .iter()
            .position(|(t, _)| (t - end).abs() <= 1e-9 * end.max(1.0));
        let index = match found {
            Some(i) => i,
            None => {
                let (setting, steps) = self.config.setting_to(end);
                tracing::info!(%setting, steps, end, "reference run");
                let start = Instant::now();
                let mut world = measure::build(self.scene, &setting)?;
                let trajectory = measure::accuracy_run(&mut world, steps, None, self.period);
                let reference = Reference {
                    setting,
                    trajectory,
                    wall: start.elapsed(),
                };
                self.runs.push((end, reference));
                self.runs.len() - 1
            }
        };
        Ok(&self.runs[index].1)
    }

    /// The horizon and the reference's own error, from the reference ending
    /// at `end` nudged and at twice its step.
    pub fn check(&mut self, end: f64) -> anyhow::Result<ReferenceCheck> {
        let start = Instant::now();
        let (setting, steps) = self.config.setting_to(end);
        let mut world = measure::build(self.scene, &setting)?;
        horizon::nudge(&mut world)?;
        tracing::info!(%setting, steps, end, "nudged reference run");
        let nudged = measure::accuracy_run(&mut world, steps, None, self.period);
        let coarser = ReferenceConfig {
            dt: self.config.dt * 2.0,
            iterations: self.config.iterations,
        };
        let (coarse, coarse_steps) = coarser.setting_to(end);
        tracing::info!(setting = %coarse, steps = coarse_steps, end, "coarser reference run");
        let mut world = measure::build(self.scene, &coarse)?;
        let coarse_run = measure::accuracy_run(&mut world, coarse_steps, None, self.period);
        let period = self.period;
        let reference = &self.get(end)?.trajectory;
        let size = reference.bounds.diagonal();
        let horizon = Horizon::measure(&reference.samples, &nudged.samples, period, size);
        Ok(ReferenceCheck {
            horizon,
            size,
            coarse,
            own_error: metrics::mean_error(
                &coarse_run.samples,
                &reference.samples,
                horizon.samples,
            ),
            end_distance: metrics::position_error(
                &coarse_run.end_positions,
                &reference.end_positions,
            ),
            wall: start.elapsed(),
        })
    }

    /// Every reference made so far, by end time.
    pub fn made(&self) -> impl Iterator<Item = &Reference> {
        self.runs.iter().map(|(_, r)| r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lands_on_the_end_time() {
        let config = ReferenceConfig {
            dt: 0.001,
            iterations: 50,
        };
        let (setting, steps) = config.setting_to(1.0);
        assert_eq!(steps, 1000);
        assert!((setting.dt * steps as f64 - 1.0).abs() < 1e-12);
        let (setting, steps) = config.setting_to(0.0105);
        assert_eq!(steps, 11);
        assert!(setting.dt <= 0.001);
        assert!((setting.dt * steps as f64 - 0.0105).abs() < 1e-12);
    }
}
