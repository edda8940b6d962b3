//! What the dt-change correction saves (`--dt-shift FROM:TO`): the scene runs at
//! FROM, switches to TO half-way, and runs on; with the exact correction
//! (`dt_correction = trajectory`, the default), with the seed's formula alone
//! (`dt_correction = seed`), and keeping the position history as it was (what
//! an engine without a correction does: every implicit velocity
//! `(p - p_old) / h` is scaled by `h_old / h_new`). Each is compared with the
//! reference trajectory at the same times: velocities just before the change
//! and one step after it, positions at the end.
//!
//! Velocities are [`World::velocities_now`] (`v + a h / 2`, the velocity at
//! the instant), in the run and in the reference alike. The mean velocity of
//! the last step, `(p - p_old) / h`, is what the seed's formula preserves, so
//! measured with it the seed's change would look free; it is not: under
//! gravity it adds `a (h' - h) / 2`.

use std::io::{self, Write};

use anyhow::Context;
use quiver_physics::{DVec3, DtCorrection, ParticleId, World};
use quiver_scene::Scene;

use super::grid::Setting;
use super::measure;
use super::metrics::position_error;
use super::reference::ReferenceConfig;

/// Changes the step without the correction: the previous positions stay, so
/// every velocity is multiplied by `h_old / h_new`. Done through the public
/// API: `set_dt` (which keeps velocities), then each velocity set back to the
/// scaled value, which puts `p_old` where it was (to rounding).
pub fn set_dt_keeping_history(world: &mut World, dt: f64) -> anyhow::Result<()> {
    let old_h = world.substep_dt();
    let velocities = world.velocities();
    world.set_dt(dt).context("dt change")?;
    let ratio = old_h / world.substep_dt();
    for (i, v) in velocities.iter().enumerate() {
        world
            .set_velocity(ParticleId(i as u32), *v * ratio)
            .context("dt change without correction")?;
    }
    Ok(())
}

/// One way of changing the step, measured.
#[derive(Clone, Debug, PartialEq)]
pub struct ShiftRow {
    pub label: &'static str,
    /// RMS velocity error against the reference just before the change (m/s).
    pub velocity_error_before: f64,
    /// The same one step (at the new dt) after the change.
    pub velocity_error_after: f64,
    /// RMS change of the particles' velocities (`velocities_now`) made by the
    /// change of step itself, before any step at the new dt (m/s): physically
    /// zero.
    pub velocity_jump: f64,
    /// Mechanical energy (kinetic from `velocities_now`) right after the
    /// change minus right before (J): physically zero.
    pub energy_jump: f64,
    /// RMS position error at the end (m).
    pub end_error: f64,
}

/// The times of the experiment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShiftPlan {
    pub from: f64,
    pub to: f64,
    /// Steps at `from`, then steps at `to`.
    pub before: u64,
    pub after: u64,
}

impl ShiftPlan {
    /// Half of `seconds` at `from` (at least one step), the rest at `to` (at least two).
    pub fn new(from: f64, to: f64, seconds: f64) -> ShiftPlan {
        let before = ((0.5 * seconds / from).round() as u64).max(1);
        let shift_time = before as f64 * from;
        let after = (((seconds - shift_time) / to).round() as u64).max(2);
        ShiftPlan {
            from,
            to,
            before,
            after,
        }
    }

    pub fn shift_time(&self) -> f64 {
        self.before as f64 * self.from
    }

    /// The three times compared: the change, one step after, the end.
    pub fn checkpoints(&self) -> [f64; 3] {
        let t = self.shift_time();
        [t, t + self.to, t + self.after as f64 * self.to]
    }
}

/// Positions and velocities of the reference at each checkpoint (increasing).
fn reference_states(
    scene: &Scene,
    config: &ReferenceConfig,
    checkpoints: &[f64],
) -> anyhow::Result<Vec<(Vec<DVec3>, Vec<DVec3>)>> {
    let mut states = Vec::new();
    let mut world: Option<World> = None;
    let mut now = 0.0;
    for &t in checkpoints {
        let (setting, steps) = config.setting_to(t - now);
        let w = match &mut world {
            Some(w) => {
                w.set_dt(setting.dt).context("reference step")?;
                w
            }
            None => world.insert(measure::build(scene, &setting)?),
        };
        for _ in 0..steps {
            w.step();
        }
        now = t;
        states.push((w.particles().positions().to_vec(), w.velocities_now()));
    }
    Ok(states)
}

/// Mechanical energy with the kinetic part from [`World::velocities_now`]
/// (`World::energy` takes the last step's mean velocity, which the seed's
/// formula keeps and the exact correction does not).
fn energy_now(world: &World) -> f64 {
    let energy = world.energy();
    let kinetic: f64 = world
        .velocities_now()
        .iter()
        .zip(world.particles().inverse_masses())
        .filter(|(_, w)| **w > 0.0)
        .map(|(v, w)| 0.5 * v.length_squared() / w)
        .sum();
    energy.total() - energy.kinetic + kinetic
}

fn rms_velocity_error(world: &World, reference: &[DVec3]) -> f64 {
    position_error(&world.velocities_now(), reference).0
}

/// Runs the experiment with the scene's own substeps, iterations and solver.
pub fn run(
    scene: &Scene,
    plan: &ShiftPlan,
    config: &ReferenceConfig,
) -> anyhow::Result<Vec<ShiftRow>> {
    let checkpoints = plan.checkpoints();
    let reference = reference_states(scene, config, &checkpoints)?;
    let solver = scene.settings().solver;
    let setting = Setting {
        dt: plan.from,
        substeps: solver.substeps,
        iterations: solver.iterations,
        solver: solver.solver,
        tolerance: solver.tolerance,
    };
    let mut rows = Vec::new();
    for (label, correction) in [
        (
            "exact (dt_correction = trajectory)",
            Some(DtCorrection::Trajectory),
        ),
        (
            "seed's formula (dt_correction = seed)",
            Some(DtCorrection::Seed),
        ),
        ("none (history kept)", None),
    ] {
        let mut world = measure::build(scene, &setting)?;
        for _ in 0..plan.before {
            world.step();
        }
        let velocity_error_before = rms_velocity_error(&world, &reference[0].1);
        let energy_before = energy_now(&world);
        let velocities_before = world.velocities_now();
        match correction {
            Some(correction) => {
                world.set_dt_correction(correction);
                world.set_dt(plan.to).context("dt change")?;
            }
            None => set_dt_keeping_history(&mut world, plan.to)?,
        }
        let energy_jump = energy_now(&world) - energy_before;
        let velocity_jump = position_error(&world.velocities_now(), &velocities_before).0;
        world.step();
        let velocity_error_after = rms_velocity_error(&world, &reference[1].1);
        for _ in 1..plan.after {
            world.step();
        }
        let end_error = position_error(world.particles().positions(), &reference[2].0).0;
        rows.push(ShiftRow {
            label,
            velocity_error_before,
            velocity_error_after,
            velocity_jump,
            energy_jump,
            end_error,
        });
    }
    Ok(rows)
}

pub fn write_table(out: &mut impl Write, plan: &ShiftPlan, rows: &[ShiftRow]) -> io::Result<()> {
    let [t, after, end] = plan.checkpoints();
    writeln!(
        out,
        "dt change {:.6} s -> {:.6} s at t = {t:.3} s; v jump and energy jump: made by the change itself; \
         v err: RMS velocity error against the reference at {t:.3} s (before) and {after:.3} s (one step after); end: positions at {end:.3} s",
        plan.from, plan.to
    )?;
    writeln!(
        out,
        "{:<40} {:>14} {:>14} {:>14} {:>14} {:>14}",
        "dt change", "v jump m/s", "energy jump J", "v err before", "v err after", "end rms err m"
    )?;
    for row in rows {
        writeln!(
            out,
            "{:<40} {:>14.4e} {:>+14.4e} {:>14.4e} {:>14.4e} {:>14.4e}",
            row.label,
            row.velocity_jump,
            row.energy_jump,
            row.velocity_error_before,
            row.velocity_error_after,
            row.end_error
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plan_splits_the_run() {
        let plan = ShiftPlan::new(1.0 / 60.0, 1.0 / 30.0, 2.0);
        assert_eq!((plan.before, plan.after), (60, 30));
        let [t, after, end] = plan.checkpoints();
        assert!((t - 1.0).abs() < 1e-12);
        assert!((after - (1.0 + 1.0 / 30.0)).abs() < 1e-12);
        assert!((end - 2.0).abs() < 1e-12);
    }

    /// A free fall switched from 60 to 6 Hz: the exact correction keeps the
    /// velocity and stays on the reference, the seed's formula jumps by
    /// `g (h' - h) / 2` (0.736 m/s), and the table says so.
    #[test]
    fn a_free_fall_shift_is_measured_against_the_trajectory() {
        let scene = Scene::from_str(
            "[world]\n[[particle]]\nposition = [0, 0, 0]\nmass = 1\n",
            "free fall",
        )
        .expect("scene");
        let plan = ShiftPlan::new(1.0 / 60.0, 1.0 / 6.0, 2.0);
        let config = ReferenceConfig {
            dt: 1.0 / 600.0,
            iterations: 1,
        };
        let rows = run(&scene, &plan, &config).expect("runs");
        let (exact, seed) = (&rows[0], &rows[1]);
        assert!(exact.velocity_jump < 1e-9, "{exact:?}");
        assert!(exact.energy_jump.abs() < 1e-9, "{exact:?}");
        assert!(exact.velocity_error_after < 1e-6, "{exact:?}");
        assert!(exact.end_error < 1e-6, "{exact:?}");
        let expected = 0.5 * 9.81 * (1.0 / 6.0 - 1.0 / 60.0);
        assert!(
            (seed.velocity_jump - expected).abs() < 1e-9,
            "{seed:?}, expected {expected}"
        );
        assert!(seed.end_error > 0.1, "{seed:?}");
        let mut table = Vec::new();
        write_table(&mut table, &plan, &rows).expect("writes");
        let table = String::from_utf8(table).expect("UTF-8");
        assert!(table.contains("7.3575e-1"), "{table}");
    }

    #[test]
    fn without_correction_velocities_scale() {
        let scene = quiver_scene::library::load_scene("pendulum").expect("built-in");
        let mut world = scene.build().expect("builds");
        for _ in 0..20 {
            world.step();
        }
        let before = world.velocities();
        let old_dt = world.dt();
        set_dt_keeping_history(&mut world, old_dt * 2.0).expect("valid dt");
        for (v, b) in world.velocities().iter().zip(&before) {
            assert!((*v - *b * 0.5).length() < 1e-9, "{v} vs {b}");
        }
        let mut corrected = scene.build().expect("builds");
        for _ in 0..20 {
            corrected.step();
        }
        let before = corrected.velocities_now();
        corrected.set_dt(old_dt * 2.0).expect("valid dt");
        for (v, b) in corrected.velocities_now().iter().zip(&before) {
            assert!((*v - *b).length() < 1e-9);
        }
    }
}
