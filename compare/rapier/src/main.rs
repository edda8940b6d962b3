//! Quiver against rapier3d on one scene, side by side in one run: `N` balls of
//! radius 0.05 m and 0.1 kg dropped from a jittered lattice (Quiver's
//! `builders::pile`, the positions copied into rapier) into an open box (a floor
//! half-space and four 0.1 m thick walls, Quiver's `builders::open_box`, the
//! same cuboids in rapier), gravity 9.81 m/s², dt 1/60 s, 4 solver iterations
//! per step in both, friction 0.5, no restitution, no damping. Rapier's bodies may not
//! sleep (the default here; `--rapier-sleep` lets them) and CCD is off.
//! Both engines run on one thread.
//!
//! Quiver runs twice: 4 iterations in one substep (1x4) and 4 substeps of one
//! iteration (4x1, the structure of rapier's 4 solver iterations; see [`Which`]).
//!
//! One untimed run of each engine measures penetration every step; then the
//! timed repeats alternate, Quiver 1x4, Quiver 4x1, rapier, …, each from a fresh
//! world, so that a noisy shared machine slows both alike. A repeat's figure is
//! its mean time per step over all `steps` steps (the fall, the impacts, the
//! settling); the figure printed is the median of the repeats.
//!
//! `cargo run --release --manifest-path compare/rapier/Cargo.toml -- [--balls N] [--steps 300] [--repeats K] [--rapier-sleep]`

use std::collections::HashMap;
use std::time::Instant;

use quiver_physics::Material;
use quiver_physics::{DVec3, SolverSettings, World, WorldSettings, builders};
use rapier3d::na::Unit;
use rapier3d::prelude::*;

const RADIUS: f64 = 0.05;
const MASS: f64 = 0.1;
const WALL_HEIGHT: f64 = 3.0;
const ITERATIONS: u32 = 4;
const DT: f64 = 1.0 / 60.0;
const SEED: u64 = 7;
const FRICTION: f64 = 0.5;

#[derive(Clone, Copy, Debug)]
struct Options {
    balls: usize,
    steps: usize,
    repeats: usize,
    rapier_sleep: bool,
}

fn parse_args() -> Result<Options, String> {
    let mut options = Options {
        balls: 4096,
        steps: 300,
        repeats: 5,
        rapier_sleep: false,
    };
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        let mut number = |name: &str| -> Result<usize, String> {
            args.next()
                .and_then(|v| v.parse().ok())
                .filter(|&v| v > 0)
                .ok_or_else(|| format!("{name} needs a positive whole number"))
        };
        match arg.as_str() {
            "--balls" => options.balls = number("--balls")?,
            "--steps" => options.steps = number("--steps")?,
            "--repeats" => options.repeats = number("--repeats")?,
            "--rapier-sleep" => options.rapier_sleep = true,
            other => {
                return Err(format!(
                    "unknown argument {other}; usage: [--balls N] [--steps 300] [--repeats K] [--rapier-sleep]"
                ));
            }
        }
    }
    Ok(options)
}

/// The box's inner half width for `balls`: about 14 lattice layers for any count.
fn half_width(balls: usize) -> f64 {
    (balls as f64 / 4096.0).sqrt()
}

/// The Quiver world of the scene (the reference for the rapier one), with its
/// 4 solver passes per step as `substeps` substeps of `4 / substeps` iterations
/// (at least one: 8 substeps make 8 passes).
fn quiver_world(balls: usize, substeps: u32, stack_mass_scaling: f64) -> World {
    let settings = WorldSettings {
        solver: SolverSettings {
            iterations: (ITERATIONS / substeps).max(1),
            substeps,
            ..SolverSettings::default()
        },
        ..WorldSettings::default()
    };
    let mut world = World::new(settings, DT).expect("valid settings");
    let mut collision = *world.collision_settings();
    collision.stack_mass_scaling = stack_mass_scaling;
    world
        .set_collision_settings(collision)
        .expect("valid collision settings");
    let material = Material {
        static_friction: FRICTION,
        kinetic_friction: 0.4,
        restitution: 0.0,
    };
    let half = half_width(balls);
    builders::open_box(&mut world, half, WALL_HEIGHT, material).expect("box");
    builders::pile(&mut world, balls, RADIUS, MASS, half, SEED).expect("pile");
    world
}

fn vector(v: DVec3) -> Vector {
    Vector::new(v.x as Real, v.y as Real, v.z as Real)
}

/// The same scene in rapier: the balls where Quiver's builder put them, the
/// floor as a half-space, the walls as the same cuboids as `open_box`.
fn rapier_world(balls: usize, sleep: bool) -> (PhysicsWorld, Vec<RigidBodyHandle>) {
    let reference = quiver_world(balls, 1, 0.0);
    let mut world = PhysicsWorld::new();
    world.gravity = vector(reference.settings().gravity);
    world.integration_parameters.dt = DT as Real;
    world.integration_parameters.num_solver_iterations = ITERATIONS as usize;
    let ground = world.insert_body(RigidBodyBuilder::fixed());
    world.insert_collider(
        ColliderBuilder::halfspace(Unit::new_unchecked(Vector::Y)).friction(FRICTION as Real),
        Some(ground),
    );
    let half = half_width(balls);
    let (thickness, h) = (0.1, WALL_HEIGHT / 2.0);
    for (center, extents) in [
        (
            DVec3::new(half + thickness, h, 0.0),
            DVec3::new(thickness, h, half + 2.0 * thickness),
        ),
        (
            DVec3::new(-half - thickness, h, 0.0),
            DVec3::new(thickness, h, half + 2.0 * thickness),
        ),
        (
            DVec3::new(0.0, h, half + thickness),
            DVec3::new(half + 2.0 * thickness, h, thickness),
        ),
        (
            DVec3::new(0.0, h, -half - thickness),
            DVec3::new(half + 2.0 * thickness, h, thickness),
        ),
    ] {
        let e = vector(extents);
        world.insert_collider(
            ColliderBuilder::cuboid(e.x, e.y, e.z)
                .translation(vector(center))
                .friction(FRICTION as Real),
            Some(ground),
        );
    }
    let handles = reference
        .particles()
        .positions()
        .iter()
        .map(|&p| {
            world
                .insert(
                    RigidBodyBuilder::dynamic()
                        .translation(vector(p))
                        .can_sleep(sleep),
                    ColliderBuilder::ball(RADIUS as Real)
                        .mass(MASS as Real)
                        .friction(FRICTION as Real)
                        .restitution(0.0),
                )
                .0
        })
        .collect();
    (world, handles)
}

/// One engine behind one interface: build, step, read positions.
trait Engine {
    fn step(&mut self);
    fn positions(&self, out: &mut Vec<DVec3>);
}

struct Quiver(World);

impl Engine for Quiver {
    fn step(&mut self) {
        self.0.step();
    }
    fn positions(&self, out: &mut Vec<DVec3>) {
        out.clear();
        out.extend_from_slice(self.0.particles().positions());
    }
}

struct Rapier(PhysicsWorld, Vec<RigidBodyHandle>);

impl Engine for Rapier {
    fn step(&mut self) {
        self.0.step();
    }
    fn positions(&self, out: &mut Vec<DVec3>) {
        out.clear();
        out.extend(self.1.iter().map(|&h| {
            let t = self.0.bodies[h].translation();
            DVec3::new(f64::from(t.x), f64::from(t.y), f64::from(t.z))
        }));
    }
}

/// The engines compared. Rapier's `num_solver_iterations = 4` runs 4 substeps
/// of one PGS iteration (plus one stabilisation pass) each, with contacts made
/// once per step; Quiver runs both readings of "4 iterations": 4 Gauss-Seidel
/// iterations in one substep (1×4), and 4 substeps of one iteration (4×1).
#[derive(Clone, Copy, Debug)]
enum Which {
    Quiver1x4,
    Quiver4x1,
    /// The `sphere-pile` library scene's setting: 8 substeps × 1 iteration
    /// with stack mass scaling ln(4) / diameter.
    Quiver8x1Scaled,
    Rapier,
}

impl Which {
    fn name(self) -> &'static str {
        match self {
            Which::Quiver1x4 => "quiver 1x4",
            Which::Quiver4x1 => "quiver 4x1",
            Which::Quiver8x1Scaled => "quiver 8x1 scaled",
            Which::Rapier => "rapier3d",
        }
    }
}

fn build(engine: Which, options: &Options) -> Box<dyn Engine> {
    match engine {
        Which::Quiver1x4 => Box::new(Quiver(quiver_world(options.balls, 1, 0.0))),
        Which::Quiver4x1 => Box::new(Quiver(quiver_world(options.balls, 4, 0.0))),
        Which::Quiver8x1Scaled => Box::new(Quiver(quiver_world(
            options.balls,
            8,
            (4.0f64).ln() / (2.0 * RADIUS),
        ))),
        Which::Rapier => {
            let (world, handles) = rapier_world(options.balls, options.rapier_sleep);
            Box::new(Rapier(world, handles))
        }
    }
}

/// Penetration of one configuration, measured independently of either engine:
/// the deepest sphere–sphere overlap `2r - d` (a uniform grid of cells `2r`,
/// each pair checked once) and the deepest overlap with the floor or a wall.
#[derive(Clone, Copy, Debug, Default)]
struct Penetration {
    spheres: f64,
    statics: f64,
}

impl Penetration {
    fn max(self, other: Penetration) -> Penetration {
        Penetration {
            spheres: self.spheres.max(other.spheres),
            statics: self.statics.max(other.statics),
        }
    }
}

fn penetration(positions: &[DVec3], half: f64) -> Penetration {
    let cell = 2.0 * RADIUS;
    let key = |p: DVec3| {
        let q = p / cell;
        (q.x.floor() as i64, q.y.floor() as i64, q.z.floor() as i64)
    };
    let mut cells: HashMap<(i64, i64, i64), Vec<usize>> = HashMap::new();
    for (i, &p) in positions.iter().enumerate() {
        cells.entry(key(p)).or_default().push(i);
    }
    let mut worst = Penetration::default();
    for (i, &p) in positions.iter().enumerate() {
        let (x, y, z) = key(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let Some(bucket) = cells.get(&(x + dx, y + dy, z + dz)) else {
                        continue;
                    };
                    for &j in bucket {
                        if j > i {
                            let overlap = 2.0 * RADIUS - p.distance(positions[j]);
                            worst.spheres = worst.spheres.max(overlap);
                        }
                    }
                }
            }
        }
        let wall = (p.x.abs() + RADIUS - half).max(p.z.abs() + RADIUS - half);
        worst.statics = worst.statics.max(RADIUS - p.y).max(wall);
    }
    worst.spheres = worst.spheres.max(0.0);
    worst.statics = worst.statics.max(0.0);
    worst
}

/// What the untimed quality run saw.
#[derive(Clone, Copy, Debug)]
struct Quality {
    during: Penetration,
    end: Penetration,
    mean_height_end: f64,
    escaped: usize,
}

fn quality(engine: Which, options: &Options) -> Quality {
    let half = half_width(options.balls);
    let mut e = build(engine, options);
    let mut positions = Vec::new();
    let mut during = Penetration::default();
    let mut end = Penetration::default();
    for _ in 0..options.steps {
        e.step();
        e.positions(&mut positions);
        end = penetration(&positions, half);
        during = during.max(end);
    }
    let escaped = positions
        .iter()
        .filter(|p| p.x.abs() > half || p.z.abs() > half || p.y < 0.0 || !p.is_finite())
        .count();
    Quality {
        during,
        end,
        mean_height_end: positions.iter().map(|p| p.y).sum::<f64>() / positions.len() as f64,
        escaped,
    }
}

/// Mean milliseconds per step over `steps` steps of a fresh world (building it
/// is not timed).
fn timed_run(engine: Which, options: &Options) -> f64 {
    let mut e = build(engine, options);
    let start = Instant::now();
    for _ in 0..options.steps {
        e.step();
    }
    let elapsed = start.elapsed().as_secs_f64();
    std::hint::black_box(&e);
    elapsed * 1.0e3 / options.steps as f64
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn main() {
    let options = match parse_args() {
        Ok(o) => o,
        Err(message) => {
            eprintln!("{message}");
            std::process::exit(2);
        }
    };
    println!(
        "scene: {} balls r = {RADIUS} m, m = {MASS} kg, box half width {:.3} m, dt 1/60 s, \
         {ITERATIONS} iterations, {} steps, {} repeats, rapier sleeping {}",
        options.balls,
        half_width(options.balls),
        options.steps,
        options.repeats,
        if options.rapier_sleep { "on" } else { "off" }
    );
    let engines = [
        Which::Quiver1x4,
        Which::Quiver4x1,
        Which::Quiver8x1Scaled,
        Which::Rapier,
    ];
    let qualities: Vec<Quality> = engines.iter().map(|&e| quality(e, &options)).collect();
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); engines.len()];
    for repeat in 0..options.repeats {
        for (k, &engine) in engines.iter().enumerate() {
            let ms = timed_run(engine, &options);
            times[k].push(ms);
            eprintln!("repeat {repeat}: {} {ms:.3} ms/step", engine.name());
        }
    }
    println!(
        "{:<10} {:>10} {:>10} {:>10} {:>12} {:>12} {:>12} {:>12} {:>9} {:>7}",
        "engine",
        "median",
        "min",
        "max",
        "sphere pen.",
        "sphere pen.",
        "wall pen.",
        "wall pen.",
        "mean y",
        "escaped"
    );
    println!(
        "{:<10} {:>10} {:>10} {:>10} {:>12} {:>12} {:>12} {:>12} {:>9} {:>7}",
        "",
        "ms/step",
        "ms/step",
        "ms/step",
        "worst (mm)",
        "end (mm)",
        "worst (mm)",
        "end (mm)",
        "end (m)",
        ""
    );
    for (k, engine) in engines.iter().enumerate() {
        let q = &qualities[k];
        let t = &times[k];
        println!(
            "{:<10} {:>10.3} {:>10.3} {:>10.3} {:>12.3} {:>12.3} {:>12.3} {:>12.3} {:>9.3} {:>7}",
            engine.name(),
            median(t.clone()),
            t.iter().copied().fold(f64::INFINITY, f64::min),
            t.iter().copied().fold(0.0, f64::max),
            q.during.spheres * 1e3,
            q.end.spheres * 1e3,
            q.during.statics * 1e3,
            q.end.statics * 1e3,
            q.mean_height_end,
            q.escaped
        );
    }
    let rapier = engines.len() - 1;
    for (k, quiver) in engines.iter().enumerate().take(rapier) {
        let pairwise: Vec<f64> = times[rapier]
            .iter()
            .zip(&times[k])
            .map(|(rapier, quiver)| rapier / quiver)
            .collect();
        println!(
            "ratio rapier3d / {}: {:.2} (medians), {:.2} (median of the side-by-side repeats)",
            quiver.name(),
            median(times[rapier].clone()) / median(times[k].clone()),
            median(pairwise)
        );
    }
}
