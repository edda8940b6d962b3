//! Quiver against rapier3d on a pile of boxes, side by side in one run: 200
//! cubes of 0.2 m and 0.5 kg at random orientations (Quiver's
//! `builders::box_pile`, seed 7, the poses copied into rapier) poured into an
//! open box 2 m wide (a floor half-space and four walls, the same cuboids in
//! rapier), gravity 9.81 m/s², dt 1/60 s, friction 0.5, no restitution, no
//! damping. Quiver runs 4 substeps × 4 iterations and rapier its default 4
//! solver iterations (4 substeps of one PGS iteration) unless told otherwise,
//! so the two can be compared at equal penetration as well as at equal
//! settings. Neither engine sleeps unless `--sleep` is given: Quiver's world
//! sleeps by default, so it is turned off here (`SleepSettings::off`) to match
//! rapier's bodies built with `can_sleep(false)`; with `--sleep` both sleep
//! with their defaults (Quiver's `SleepSettings::default`, rapier's
//! `can_sleep(true)`). CCD is off. Both on one thread.
//!
//! One untimed run of each engine measures, every step, the deepest overlap
//! of any two boxes, by one separating-axis test on the poses both engines
//! report (`quiver_physics::bodies::box_overlap`), so the two are measured
//! alike; then the timed repeats alternate Quiver, rapier, …, each from a
//! fresh world. A repeat's figure is its mean time per step over `steps`
//! steps (the pour, the impacts, the settling); the figure printed is the
//! median of the repeats.
//!
//! `cargo run --release --manifest-path compare/rapier/Cargo.toml --bin box_pile -- [--steps 600] [--repeats 5] [--quiver-iterations 4] [--quiver-substeps 4] [--rapier-iterations 4] [--sleep]`

use std::time::Instant;

use quiver_compare_rapier::{open_box, vector};
use quiver_physics::bodies::{BodyId, Pose, box_overlap};
use quiver_physics::stats::median;
use quiver_physics::{
    DQuat, DVec3, Material, SleepSettings, SolverSettings, World, WorldSettings, builders,
};
use rapier3d::prelude::*;

const COUNT: usize = 200;
const SIZE: f64 = 0.2;
const MASS: f64 = 0.5;
const HALF_WIDTH: f64 = 1.0;
const WALL_HEIGHT: f64 = 4.0;
const DT: f64 = 1.0 / 60.0;
const FRICTION: f64 = 0.5;

#[derive(Clone, Copy, Debug)]
struct Options {
    steps: usize,
    repeats: usize,
    quiver_iterations: u32,
    quiver_substeps: u32,
    rapier_iterations: usize,
    /// Both engines may sleep (each with its defaults); neither does otherwise.
    sleep: bool,
}

fn parse_args() -> Result<Options, String> {
    let mut options = Options {
        steps: 600,
        repeats: 5,
        quiver_iterations: 4,
        quiver_substeps: 4,
        rapier_iterations: 4,
        sleep: false,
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
            "--steps" => options.steps = number("--steps")?,
            "--repeats" => options.repeats = number("--repeats")?,
            "--quiver-iterations" => {
                options.quiver_iterations = number("--quiver-iterations")? as u32
            }
            "--quiver-substeps" => options.quiver_substeps = number("--quiver-substeps")? as u32,
            "--rapier-iterations" => options.rapier_iterations = number("--rapier-iterations")?,
            "--sleep" => options.sleep = true,
            other => {
                return Err(format!(
                    "unknown argument {other}; usage: [--steps 600] [--repeats 5] [--quiver-iterations 4] [--quiver-substeps 4] [--rapier-iterations 4] [--sleep]"
                ));
            }
        }
    }
    Ok(options)
}

fn quiver_world(iterations: u32, substeps: u32, sleep: bool) -> (World, Vec<BodyId>) {
    let settings = WorldSettings {
        solver: SolverSettings {
            iterations,
            substeps,
            ..SolverSettings::default()
        },
        ..WorldSettings::default()
    };
    let mut world = World::new(settings, DT).expect("valid settings");
    if !sleep {
        world
            .set_sleep_settings(SleepSettings::off())
            .expect("valid settings");
    }
    let material = Material {
        static_friction: FRICTION,
        kinetic_friction: 0.4,
        restitution: 0.0,
    };
    let desc = builders::BoxPileDesc {
        count: COUNT,
        size: SIZE,
        mass: MASS,
        half_width: HALF_WIDTH,
        wall_height: WALL_HEIGHT,
        seed: 7,
        material,
    };
    let boxes = builders::box_pile(&mut world, &desc, None).expect("pile");
    (world, boxes)
}

/// The same scene in rapier: the cubes where Quiver's builder put them, the
/// floor as a half-space, the walls as `open_box`'s cuboids.
fn rapier_world(iterations: usize, sleep: bool) -> (PhysicsWorld, Vec<RigidBodyHandle>) {
    let (reference, boxes) = quiver_world(4, 4, false);
    let mut world = PhysicsWorld::new();
    world.gravity = vector(reference.settings().gravity);
    world.integration_parameters.dt = DT as Real;
    world.integration_parameters.num_solver_iterations = iterations;
    open_box(&mut world, HALF_WIDTH, WALL_HEIGHT, FRICTION);
    let handles = boxes
        .iter()
        .map(|&b| {
            let pose = reference.body_pose(b).expect("rigid");
            let (axis, angle) = pose.orientation.to_axis_angle();
            let e = (SIZE / 2.0) as Real;
            world
                .insert(
                    RigidBodyBuilder::dynamic()
                        .translation(vector(pose.position))
                        .rotation(vector(axis * angle))
                        .can_sleep(sleep),
                    ColliderBuilder::cuboid(e, e, e)
                        .mass(MASS as Real)
                        .friction(FRICTION as Real)
                        .restitution(0.0),
                )
                .0
        })
        .collect();
    (world, handles)
}

/// One engine behind one interface: step, read the boxes' poses.
trait Engine {
    fn step(&mut self);
    fn poses(&self, out: &mut Vec<Pose>);
}

struct Quiver(World, Vec<BodyId>);

impl Engine for Quiver {
    fn step(&mut self) {
        self.0.step();
    }
    fn poses(&self, out: &mut Vec<Pose>) {
        out.clear();
        out.extend(self.1.iter().map(|&b| self.0.body_pose(b).expect("rigid")));
    }
}

struct Rapier(PhysicsWorld, Vec<RigidBodyHandle>);

impl Engine for Rapier {
    fn step(&mut self) {
        self.0.step();
    }
    fn poses(&self, out: &mut Vec<Pose>) {
        out.clear();
        out.extend(self.1.iter().map(|&h| {
            let body = &self.0.bodies[h];
            let (t, q) = (body.translation(), body.rotation());
            Pose {
                position: DVec3::new(f64::from(t.x), f64::from(t.y), f64::from(t.z)),
                orientation: DQuat::from_xyzw(
                    f64::from(q.x),
                    f64::from(q.y),
                    f64::from(q.z),
                    f64::from(q.w),
                )
                .normalize(),
            }
        }));
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Which {
    Quiver,
    Rapier,
}

fn build(which: Which, options: &Options) -> Box<dyn Engine> {
    match which {
        Which::Quiver => {
            let (world, boxes) = quiver_world(
                options.quiver_iterations,
                options.quiver_substeps,
                options.sleep,
            );
            Box::new(Quiver(world, boxes))
        }
        Which::Rapier => {
            let (world, handles) = rapier_world(options.rapier_iterations, options.sleep);
            Box::new(Rapier(world, handles))
        }
    }
}

/// The deepest overlap of any two boxes.
fn deepest(poses: &[Pose]) -> f64 {
    let half = DVec3::splat(SIZE / 2.0);
    let mut worst = 0.0f64;
    for i in 0..poses.len() {
        for j in i + 1..poses.len() {
            if (poses[i].position - poses[j].position).length() < SIZE * 3f64.sqrt() {
                worst = worst.max(box_overlap(&poses[i], half, &poses[j], half));
            }
        }
    }
    worst
}

/// What the untimed run saw: the deepest overlap during the run and at its
/// end, the boxes outside the walls, and the mean height at the end.
fn quality(which: Which, options: &Options) -> (f64, f64, usize, f64) {
    let mut engine = build(which, options);
    let mut poses = Vec::new();
    let (mut during, mut end) = (0.0f64, 0.0);
    for _ in 0..options.steps {
        engine.step();
        engine.poses(&mut poses);
        end = deepest(&poses);
        during = during.max(end);
    }
    let escaped = poses
        .iter()
        .filter(|p| {
            let c = p.position;
            !c.is_finite() || c.x.abs() > HALF_WIDTH || c.z.abs() > HALF_WIDTH || c.y < 0.0
        })
        .count();
    let height = poses.iter().map(|p| p.position.y).sum::<f64>() / poses.len() as f64;
    (during, end, escaped, height)
}

fn timed_run(which: Which, options: &Options) -> f64 {
    let mut engine = build(which, options);
    let start = Instant::now();
    for _ in 0..options.steps {
        engine.step();
    }
    let elapsed = start.elapsed().as_secs_f64();
    std::hint::black_box(&engine);
    elapsed * 1.0e3 / options.steps as f64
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
        "scene: {COUNT} cubes of {SIZE} m, {MASS} kg, into a {} m wide box, dt 1/60 s, {} steps, \
         {} repeats; quiver {} substeps x {} iterations, rapier {} iterations, {}",
        2.0 * HALF_WIDTH,
        options.steps,
        options.repeats,
        options.quiver_substeps,
        options.quiver_iterations,
        options.rapier_iterations,
        if options.sleep {
            "both sleeping (each engine's defaults)"
        } else {
            "no sleeping"
        }
    );
    let engines = [Which::Quiver, Which::Rapier];
    let qualities: Vec<_> = engines.iter().map(|&e| quality(e, &options)).collect();
    let mut times = vec![Vec::new(); engines.len()];
    for repeat in 0..options.repeats {
        for (k, &engine) in engines.iter().enumerate() {
            let ms = timed_run(engine, &options);
            eprintln!("repeat {repeat}: {engine:?} {ms:.3} ms/step");
            times[k].push(ms);
        }
    }
    println!(
        "{:<8} {:>9} {:>9} {:>9} {:>16} {:>16} {:>8} {:>9}",
        "engine", "median", "min", "max", "overlap worst", "overlap end", "escaped", "mean y"
    );
    for (k, engine) in engines.iter().enumerate() {
        let (during, end, escaped, height) = qualities[k];
        let t = &times[k];
        println!(
            "{:<8} {:>9.3} {:>9.3} {:>9.3} {:>13.2} mm {:>13.2} mm {:>8} {:>7.3} m",
            format!("{engine:?}"),
            median(&mut t.clone()),
            t.iter().copied().fold(f64::INFINITY, f64::min),
            t.iter().copied().fold(0.0, f64::max),
            during * 1e3,
            end * 1e3,
            escaped,
            height
        );
    }
    let mut pairwise: Vec<f64> = times[1].iter().zip(&times[0]).map(|(r, q)| r / q).collect();
    println!(
        "ratio rapier3d / quiver: {:.2} (medians), {:.2} (median of the side-by-side repeats)",
        median(&mut times[1].clone()) / median(&mut times[0].clone()),
        median(&mut pairwise)
    );
}
