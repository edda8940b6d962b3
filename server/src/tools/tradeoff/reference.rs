//! The reference run a setting is compared with: the same scene at a very
//! small step (one substep) and many Gauss-Seidel iterations, positions in
//! f64 like every run. Run once per end time and kept for the invocation.

use std::time::{Duration, Instant};

use quiver_physics::SolverKind;
use quiver_scene::Scene;

use super::grid::Setting;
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

/// References by end time, made on first use.
#[derive(Debug)]
pub struct ReferenceCache<'a> {
    scene: &'a Scene,
    config: ReferenceConfig,
    runs: Vec<(f64, Reference)>,
}

impl<'a> ReferenceCache<'a> {
    pub fn new(scene: &'a Scene, config: ReferenceConfig) -> Self {
        Self {
            scene,
            config,
            runs: Vec::new(),
        }
    }

    pub fn config(&self) -> ReferenceConfig {
        self.config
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
                let trajectory = measure::accuracy_run(&mut world, steps, None);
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

    /// How far the reference ending at `end` is from one at half its step and
    /// twice its iterations: RMS and largest end-position distance (m). Errors
    /// of this size or less are within the reference's own error.
    pub fn self_check(&mut self, end: f64) -> anyhow::Result<(f64, f64)> {
        let finer = ReferenceConfig {
            dt: self.config.dt / 2.0,
            iterations: self.config.iterations.saturating_mul(2),
        };
        let (setting, steps) = finer.setting_to(end);
        tracing::info!(%setting, steps, end, "reference self-check run");
        let mut world = measure::build(self.scene, &setting)?;
        let finer_run = measure::accuracy_run(&mut world, steps, None);
        let reference = self.get(end)?;
        Ok(metrics::position_error(
            &finer_run.end_positions,
            &reference.trajectory.end_positions,
        ))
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
