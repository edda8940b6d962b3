//! One run of a scene at one setting: the accuracy run (metrics between steps,
//! positions sampled on a common clock, instability checks) and the timing
//! runs (nothing but `World::step` inside the timed loop).
//!
//! Samples are taken every `period` seconds from 0 on, the same instants in
//! every run of an invocation, so a setting and the reference are compared at
//! equal times whatever their steps. A sample time that falls between two
//! steps is interpolated linearly between them (the setting's own trajectory
//! between its steps, which is all a renderer would have).
//!
//! Energy is read at the middle of the last substep (see
//! [`metrics::midpoint_energy`]): the Verlet velocity is the mean over that
//! substep, so pairing it with the end position would read a swinging
//! pendulum's energy `m v·g h / 2` high and low in turn, enough to hide a gain.
//! Every scene the tool runs is passive (no input, gravity and springs
//! conservative, restitution at most 1), so energy rising beyond
//! [`ENERGY_GAIN_TOLERANCE`] of the scene's energy scale is the numerics making
//! it: the run is unstable.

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
    /// The mechanical energy rose past the tolerance (energy made by the
    /// numerics: the scenes are passive).
    EnergyGain,
    /// A particle left the reference's bounds, grown by their own size.
    Escape,
}

impl fmt::Display for Instability {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Instability::NotFinite => "nan",
            Instability::EnergyGain => "energy-gain",
            Instability::Escape => "escape",
        })
    }
}

/// The share of a scene's energy scale a run may gain before it is flagged
/// unstable: lifting every movable mass by 1% of the scene's size.
pub const ENERGY_GAIN_TOLERANCE: f64 = 0.01;

/// The limits a run must stay within, derived from the reference run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Largest mechanical energy allowed (J): the higher of the start's and the
    /// reference's highest (contacts that start overlapping push apart, in the
    /// reference too), plus [`ENERGY_GAIN_TOLERANCE`] of the energy scale.
    pub max_energy: f64,
    pub bounds: Bounds,
}

impl Limits {
    /// The reference's bounds grown by their diagonal (at least 1 m); the
    /// energy scale is that of lifting every movable mass by that size (or of
    /// giving it 1 m/s, in a world without gravity), plus the kinetic energy
    /// at the start.
    pub fn new(reference: &Trajectory, world: &World) -> Limits {
        let size = reference.bounds.diagonal().max(1.0);
        let mass: f64 = world
            .particles()
            .inverse_masses()
            .iter()
            .filter(|w| **w > 0.0)
            .map(|w| 1.0 / w)
            .sum();
        let start = metrics::midpoint_energy(world);
        let scale =
            (mass * world.settings().gravity.length() * size).max(0.5 * mass) + start.kinetic;
        Limits {
            max_energy: start.total().max(reference.max_energy) + ENERGY_GAIN_TOLERANCE * scale,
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
    /// Mechanical energy before the first step and after the last, and the
    /// highest after any step (J, [`metrics::midpoint_energy`]).
    pub energy_start: f64,
    pub energy_end: f64,
    pub max_energy: f64,
    /// Largest relative stretch after any step; `None` without rods or ropes.
    pub max_stretch: Option<f64>,
    /// Deepest penetration after any step (m); `None` when nothing collides.
    pub max_penetration: Option<f64>,
    pub max_rms_speed: f64,
    /// Every position after every step.
    pub bounds: Bounds,
    /// The first instability and the simulated time it was seen at.
    pub unstable: Option<(Instability, f64)>,
    /// Positions at `0, period, 2 period, ...` up to the time reached.
    pub samples: Vec<Vec<DVec3>>,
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

/// Runs `steps` steps, measuring after each and sampling positions every
/// `period` seconds; stops at the first instability when `limits` are given.
pub fn accuracy_run(
    world: &mut World,
    steps: u64,
    limits: Option<&Limits>,
    period: f64,
) -> Trajectory {
    let energy_start = metrics::midpoint_energy(world).total();
    let mut max_energy = energy_start;
    let mut bounds = Bounds::of(world.particles().positions());
    let mut max_stretch = metrics::max_relative_stretch(world);
    let mut max_penetration: Option<f64> = None;
    let collides = metrics::collides(world);
    let mut max_rms_speed = metrics::rms_speed(world).0;
    let mut unstable = None;
    let mut samples = vec![world.particles().positions().to_vec()];
    let mut before: Vec<DVec3> = Vec::new();
    let mut done = 0;
    // Half a nanosecond of slack: sample and step times are sums of floats.
    let slack = 0.5e-9;
    while done < steps {
        let t0 = world.time();
        let next = samples.len() as f64 * period;
        let sampling = t0 + world.dt() >= next - slack;
        if sampling {
            before.clear();
            before.extend_from_slice(world.particles().positions());
        }
        world.step();
        done += 1;
        let positions = world.particles().positions();
        if sampling {
            let t1 = world.time();
            while (samples.len() as f64 * period) <= t1 + slack {
                let t = samples.len() as f64 * period;
                let f = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
                samples.push(
                    before
                        .iter()
                        .zip(positions)
                        .map(|(a, b)| a.lerp(*b, f))
                        .collect(),
                );
            }
        }
        bounds.include(positions);
        if let Some(s) = metrics::max_relative_stretch(world) {
            max_stretch = Some(max_stretch.unwrap_or(0.0).max(s));
        }
        if collides && let Some(p) = metrics::max_penetration(world) {
            max_penetration = Some(max_penetration.unwrap_or(0.0).max(p));
        }
        let (speed, finite) = metrics::rms_speed(world);
        max_rms_speed = max_rms_speed.max(speed);
        let energy = metrics::midpoint_energy(world).total();
        max_energy = max_energy.max(energy);
        if let Some(limits) = limits {
            let found = if !finite {
                Some(Instability::NotFinite)
            } else if energy > limits.max_energy {
                Some(Instability::EnergyGain)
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
        energy_end: metrics::midpoint_energy(world).total(),
        max_energy,
        max_stretch,
        max_penetration,
        max_rms_speed,
        bounds,
        unstable,
        samples,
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
