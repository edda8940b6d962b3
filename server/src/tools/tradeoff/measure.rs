//! One run of a scene at one setting: the accuracy run (metrics between steps,
//! instability checks) and the timing runs (nothing but `World::step` inside
//! the timed loop).

use std::fmt;
use std::time::{Duration, Instant};

use anyhow::Context;
use quiver_physics::{DVec3, World};
use quiver_scene::Scene;

use super::grid::Setting;
use super::metrics::{self, Bounds};

/// How a run went wrong.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Instability {
    /// A position or velocity became NaN or infinite.
    NotFinite,
    /// The mechanical energy rose past the limit (energy made by the numerics).
    BlowUp,
    /// A particle left the reference's bounds, grown by their own size.
    Escape,
}

impl fmt::Display for Instability {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Instability::NotFinite => "nan",
            Instability::BlowUp => "blow-up",
            Instability::Escape => "escape",
        })
    }
}

/// The limits a run must stay within, derived from the reference run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Largest mechanical energy allowed (J): a passive scene cannot gain energy.
    pub max_energy: f64,
    pub bounds: Bounds,
}

impl Limits {
    /// The reference's bounds grown by their diagonal (at least 1 m); an energy
    /// gain at most that of lifting every movable mass by that size (or of
    /// giving it 1 m/s, in a world without gravity) over the start.
    pub fn new(reference: &Trajectory, world: &World) -> Limits {
        let size = reference.bounds.diagonal().max(1.0);
        let mass: f64 = world
            .particles()
            .inverse_masses()
            .iter()
            .filter(|w| **w > 0.0)
            .map(|w| 1.0 / w)
            .sum();
        let gain = (mass * world.settings().gravity.length() * size).max(0.5 * mass);
        Limits {
            max_energy: world.energy().total() + gain,
            bounds: reference.bounds.grown(size),
        }
    }
}

/// What the accuracy run saw.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// Steps run (fewer than asked when the run went unstable).
    pub steps: u64,
    /// Simulated time reached (s).
    pub time: f64,
    pub end_positions: Vec<DVec3>,
    pub end_velocities: Vec<DVec3>,
    /// Mechanical energy before the first step and after the last (J).
    pub energy_start: f64,
    pub energy_end: f64,
    /// Largest relative stretch after any step; `None` without rods or ropes.
    pub max_stretch: Option<f64>,
    /// Deepest penetration after any step (m); `None` when nothing collides.
    pub max_penetration: Option<f64>,
    pub max_rms_speed: f64,
    /// Every position after every step.
    pub bounds: Bounds,
    /// The first instability and the simulated time it was seen at.
    pub unstable: Option<(Instability, f64)>,
}

impl Trajectory {
    /// `(energy_end - energy_start) / time` (J/s).
    pub fn energy_drift(&self) -> f64 {
        if self.time > 0.0 {
            (self.energy_end - self.energy_start) / self.time
        } else {
            0.0
        }
    }
}

/// The scene built at the setting's step and solver (see `Scene::with_stepping`).
pub fn build(scene: &Scene, setting: &Setting) -> anyhow::Result<World> {
    let solver = setting.solver_settings(scene.settings().solver);
    let stepped = scene
        .with_stepping(solver, setting.dt)
        .with_context(|| format!("setting {setting}"))?;
    stepped
        .build()
        .with_context(|| format!("cannot build the scene at {setting}"))
}

/// Runs `steps` steps, measuring after each; stops at the first instability
/// when `limits` are given.
pub fn accuracy_run(world: &mut World, steps: u64, limits: Option<&Limits>) -> Trajectory {
    let energy_start = world.energy().total();
    let mut bounds = Bounds::of(world.particles().positions());
    let mut max_stretch = metrics::max_relative_stretch(world);
    let mut max_penetration: Option<f64> = None;
    let collides = metrics::collides(world);
    let mut max_rms_speed = metrics::rms_speed(world).0;
    let mut unstable = None;
    let mut done = 0;
    while done < steps {
        world.step();
        done += 1;
        let positions = world.particles().positions();
        bounds.include(positions);
        if let Some(s) = metrics::max_relative_stretch(world) {
            max_stretch = Some(max_stretch.unwrap_or(0.0).max(s));
        }
        if collides && let Some(p) = metrics::max_penetration(world) {
            max_penetration = Some(max_penetration.unwrap_or(0.0).max(p));
        }
        let (speed, finite) = metrics::rms_speed(world);
        max_rms_speed = max_rms_speed.max(speed);
        if let Some(limits) = limits {
            let found = if !finite {
                Some(Instability::NotFinite)
            } else if world.energy().total() > limits.max_energy {
                Some(Instability::BlowUp)
            } else if !limits.bounds.contains_all(positions) {
                Some(Instability::Escape)
            } else {
                None
            };
            if let Some(kind) = found {
                unstable = Some((kind, world.time()));
                break;
            }
        }
    }
    Trajectory {
        steps: done,
        time: world.time(),
        end_positions: world.particles().positions().to_vec(),
        end_velocities: world.velocities(),
        energy_start,
        energy_end: world.energy().total(),
        max_stretch,
        max_penetration,
        max_rms_speed,
        bounds,
        unstable,
    }
}

/// The wall time of `steps` steps from a freshly built world, `runs` times.
pub fn timing_runs(
    scene: &Scene,
    setting: &Setting,
    steps: u64,
    runs: usize,
) -> anyhow::Result<Vec<Duration>> {
    let mut out = Vec::with_capacity(runs);
    for _ in 0..runs {
        let mut world = build(scene, setting)?;
        let start = Instant::now();
        for _ in 0..steps {
            std::hint::black_box(world.step());
        }
        out.push(start.elapsed());
    }
    Ok(out)
}
