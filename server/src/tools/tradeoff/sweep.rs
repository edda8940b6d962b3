//! Every setting of the grid, measured against the reference: one [`Row`] each.
//! A setting is scored by its RMS distance from the reference averaged over
//! the predictability horizon ([`super::horizon`]); the end-of-run distance is
//! kept beside it, and a setting closer to the reference than the reference's
//! own error is `unresolved` ([`super::reference`]).

use quiver_scene::Scene;

use super::grid::Setting;
use super::measure::{self, Instability, Limits};
use super::metrics;
use super::reference::{ReferenceCache, ReferenceCheck};
use super::retention::{self, Retention};

/// One setting's cost and accuracy.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub setting: Setting,
    /// Steps run (fewer than planned after an instability).
    pub steps: u64,
    /// Simulated time reached (s).
    pub time: f64,
    /// Median wall time of one step over the timing runs (s).
    pub step_seconds: f64,
    /// Median wall time per simulated second (s/s).
    pub cost: f64,
    /// RMS distance from the reference averaged over the horizon (m): the
    /// setting's score.
    pub error: f64,
    /// Whether `error` is at or below the reference's own error.
    pub unresolved: bool,
    /// RMS and largest distance from the reference's end positions (m).
    pub rms_error: f64,
    pub max_error: f64,
    /// Largest relative stretch of rods and ropes after any step.
    pub max_stretch: Option<f64>,
    /// Deepest contact penetration after any step (m).
    pub max_penetration: Option<f64>,
    /// `(E_end - E_start) / T` (J/s), and the same minus the reference's.
    pub energy_drift: f64,
    pub energy_drift_vs_reference: f64,
    pub unstable: Option<(Instability, f64)>,
    /// Spin and swing kept at this setting.
    pub retention: Retention,
    /// On the Pareto front of cost against the chosen error (set by `pareto`).
    pub pareto: bool,
}

impl Row {
    pub fn is_stable(&self) -> bool {
        self.unstable.is_none()
    }

    /// Stable, and its error larger than the reference's own.
    pub fn is_resolved(&self) -> bool {
        self.is_stable() && !self.unresolved
    }
}

/// How to measure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepConfig {
    /// Simulated seconds per run.
    pub seconds: f64,
    /// Timing runs per setting (the median is reported).
    pub runs: usize,
}

/// Measures one setting.
pub fn measure_setting(
    scene: &Scene,
    setting: &Setting,
    config: &SweepConfig,
    references: &mut ReferenceCache<'_>,
    check: &ReferenceCheck,
) -> anyhow::Result<Row> {
    let planned = setting.steps_for(config.seconds);
    let end = planned as f64 * setting.dt;
    let period = references.period();
    let reference = references.get(end)?;
    let mut world = measure::build(scene, setting)?;
    let limits = Limits::new(&reference.trajectory, &world);
    let run = measure::accuracy_run(&mut world, planned, Some(&limits), period);
    let ((rms_error, max_error), error) = match run.unstable {
        Some(_) => ((f64::NAN, f64::NAN), f64::NAN),
        None => {
            let within = check
                .horizon
                .samples
                .min(run.samples.len().saturating_sub(1))
                .min(reference.trajectory.samples.len().saturating_sub(1));
            (
                metrics::position_error(&run.end_positions, &reference.trajectory.end_positions),
                metrics::mean_error(&run.samples, &reference.trajectory.samples, within),
            )
        }
    };
    let drift = run.energy_drift();
    let drift_vs_reference = drift - reference.trajectory.energy_drift();
    let mut per_step: Vec<f64> = measure::timing_runs(scene, setting, run.steps, config.runs)?
        .into_iter()
        .map(|d| d.as_secs_f64() / run.steps.max(1) as f64)
        .collect();
    let step_seconds = quiver_physics::stats::median(&mut per_step);
    Ok(Row {
        setting: *setting,
        steps: run.steps,
        time: run.time,
        step_seconds,
        cost: step_seconds / setting.dt,
        error,
        unresolved: run.unstable.is_none() && !(error > check.own_error),
        rms_error,
        max_error,
        max_stretch: run.max_stretch,
        max_penetration: run.max_penetration,
        energy_drift: drift,
        energy_drift_vs_reference: drift_vs_reference,
        unstable: run.unstable,
        retention: retention::measure(scene.settings(), setting)?,
        pareto: false,
    })
}

/// Measures every setting in order.
pub fn sweep(
    scene: &Scene,
    settings: &[Setting],
    config: &SweepConfig,
    references: &mut ReferenceCache<'_>,
    check: &ReferenceCheck,
) -> anyhow::Result<Vec<Row>> {
    let mut rows = Vec::with_capacity(settings.len());
    for (n, setting) in settings.iter().enumerate() {
        let row = measure_setting(scene, setting, config, references, check)?;
        tracing::info!(
            "{}/{} {setting}: {:.3} ms/sim-s, error {:.3e} m{}",
            n + 1,
            settings.len(),
            row.cost * 1e3,
            row.error,
            row.unstable
                .map(|(k, t)| format!(", UNSTABLE ({k} at {t:.2} s)"))
                .unwrap_or_default()
        );
        rows.push(row);
    }
    Ok(rows)
}
