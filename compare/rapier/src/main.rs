//! Quiver's library scene `sphere-pile`, as it ships, against rapier3d on the
//! same scene, side by side in one run. Rapier gets the scene's spheres (the
//! positions of the built world), its open box (the floor as a half-space, the
//! same four wall cuboids), gravity, dt, friction (the material's static
//! coefficient) and damping (as rapier's linear damping `-ln(1 - d)` per
//! second), and its own defaults otherwise, as its users run it: 4 solver
//! iterations and **sleeping on** (`--rapier-no-sleep` turns it off); CCD off.
//! `--quiver-no-sleep` turns Quiver's sleeping off. Both engines run on one
//! thread.
//!
//! One untimed run of each engine measures, every step, the deepest overlap of
//! two spheres and of a sphere with the floor or a wall (on a grid of its own,
//! the same for both), and notes when every sphere sleeps; then the timed
//! repeats alternate the engines, each from a fresh world to the last
//! checkpoint, reading the clock at every checkpoint (`--steps 300,1200`), so a
//! repeat gives the mean time per step over the first 300 steps (the fall, the
//! impacts, the settling) and over the first 1,200 (once the pile rests). A
//! figure is the median of the repeats; a ratio is the median of the
//! side-by-side repeats' ratios, so a noisy shared machine slows both alike.
//!
//! `cargo run --release --manifest-path compare/rapier/Cargo.toml -- [--steps 300,1200] [--repeats 5] [--rapier-no-sleep] [--quiver-no-sleep]`

use std::collections::HashMap;
use std::time::Instant;

use quiver_compare_rapier::{open_box, vector};
use quiver_physics::builders::PileDesc;
use quiver_physics::{DVec3, SleepSettings, World, stats};
use quiver_scene::{BodySpec, Scene, library};
use rapier3d::prelude::*;

#[derive(Clone, Debug)]
struct Options {
    /// Checkpoints, ascending: the run goes to the last.
    steps: Vec<usize>,
    repeats: usize,
    rapier_sleep: bool,
    quiver_sleep: bool,
}

const USAGE: &str =
    "usage: [--steps 300,1200] [--repeats 5] [--rapier-no-sleep] [--quiver-no-sleep]";

fn parse_args() -> Result<Options, String> {
    let mut options = Options {
        steps: vec![300, 1200],
        repeats: 5,
        rapier_sleep: true,
        quiver_sleep: true,
    };
    let mut args = std::env::args().skip(1);
    let positive = |name: &str, v: Option<String>| -> Result<usize, String> {
        v.and_then(|v| v.parse().ok())
            .filter(|&v| v > 0)
            .ok_or_else(|| format!("{name} needs a positive whole number; {USAGE}"))
    };
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--steps" => {
                let list = args.next().unwrap_or_default();
                options.steps = list
                    .split(',')
                    .map(|s| positive("--steps", Some(s.to_owned())))
                    .collect::<Result<_, _>>()?;
                options.steps.sort_unstable();
                options.steps.dedup();
            }
            "--repeats" => options.repeats = positive("--repeats", args.next())?,
            "--rapier-no-sleep" => options.rapier_sleep = false,
            "--quiver-no-sleep" => options.quiver_sleep = false,
            other => return Err(format!("unknown argument {other}; {USAGE}")),
        }
    }
    Ok(options)
}

/// The library scene and its pile, which the rapier world copies.
struct PileScene {
    scene: Scene,
    pile: PileDesc,
}

fn load() -> Result<PileScene, String> {
    let scene = library::load_scene("sphere-pile").map_err(|e| e.to_string())?;
    let pile = scene
        .bodies()
        .iter()
        .find_map(|b| match &b.spec {
            BodySpec::Pile(desc) => Some(*desc),
            _ => None,
        })
        .ok_or("the sphere-pile scene has no pile body")?;
    Ok(PileScene { scene, pile })
}

impl PileScene {
    fn quiver(&self, sleep: bool) -> World {
        let mut world = self.scene.build().expect("the library scene builds");
        let settings = SleepSettings {
            enabled: sleep,
            ..*world.sleep_settings()
        };
        world.set_sleep_settings(settings).expect("valid settings");
        world
    }

    /// The same scene in rapier: the spheres where the built world has them,
    /// the floor as a half-space, the walls as `open_box`'s cuboids.
    fn rapier(&self, sleep: bool) -> (PhysicsWorld, Vec<RigidBodyHandle>) {
        let reference = self.quiver(false);
        let pile = &self.pile;
        let friction = pile.material.static_friction as Real;
        let mut world = PhysicsWorld::new();
        world.gravity = vector(reference.settings().gravity);
        world.integration_parameters.dt = reference.dt() as Real;
        open_box(
            &mut world,
            pile.half_width,
            pile.wall_height,
            pile.material.static_friction,
        );
        // The same fraction of velocity lost per second: e^{-c} = 1 - d.
        let damping = -(1.0 - reference.settings().damping).ln() as Real;
        let handles = reference
            .particles()
            .positions()
            .iter()
            .map(|&p| {
                world
                    .insert(
                        RigidBodyBuilder::dynamic()
                            .translation(vector(p))
                            .linear_damping(damping)
                            .can_sleep(sleep),
                        ColliderBuilder::ball(pile.radius as Real)
                            .mass(pile.mass as Real)
                            .friction(friction)
                            .restitution(pile.material.restitution as Real),
                    )
                    .0
            })
            .collect();
        (world, handles)
    }
}

/// One engine behind one interface: step, read positions, ask who sleeps.
trait Engine {
    fn step(&mut self);
    fn positions(&self, out: &mut Vec<DVec3>);
    fn all_asleep(&self) -> bool;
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
    fn all_asleep(&self) -> bool {
        self.0.asleep_count() == self.0.particle_count()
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
    fn all_asleep(&self) -> bool {
        self.1.iter().all(|&h| self.0.bodies[h].is_sleeping())
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Which {
    Quiver,
    Rapier,
}

impl Which {
    fn name(self) -> &'static str {
        match self {
            Which::Quiver => "quiver",
            Which::Rapier => "rapier3d",
        }
    }
}

fn build(engine: Which, scene: &PileScene, options: &Options) -> Box<dyn Engine> {
    match engine {
        Which::Quiver => Box::new(Quiver(scene.quiver(options.quiver_sleep))),
        Which::Rapier => {
            let (world, handles) = scene.rapier(options.rapier_sleep);
            Box::new(Rapier(world, handles))
        }
    }
}

/// The deepest overlap of two spheres (`2r - d`, a uniform grid of cells
/// `2r`, each pair once) and of a sphere with the floor or a wall.
#[derive(Clone, Copy, Debug, Default)]
struct Overlap {
    spheres: f64,
    walls: f64,
}

impl Overlap {
    fn max(self, other: Overlap) -> Overlap {
        Overlap {
            spheres: self.spheres.max(other.spheres),
            walls: self.walls.max(other.walls),
        }
    }
}

fn overlap(positions: &[DVec3], pile: &PileDesc) -> Overlap {
    let (radius, half) = (pile.radius, pile.half_width);
    let cell = 2.0 * radius;
    let key = |p: DVec3| {
        let q = p / cell;
        (q.x.floor() as i64, q.y.floor() as i64, q.z.floor() as i64)
    };
    let mut cells: HashMap<(i64, i64, i64), Vec<usize>> = HashMap::new();
    for (i, &p) in positions.iter().enumerate() {
        cells.entry(key(p)).or_default().push(i);
    }
    let mut worst = Overlap::default();
    for (i, &p) in positions.iter().enumerate() {
        let (x, y, z) = key(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let Some(bucket) = cells.get(&(x + dx, y + dy, z + dz)) else {
                        continue;
                    };
                    for &j in bucket.iter().filter(|&&j| j > i) {
                        worst.spheres = worst.spheres.max(2.0 * radius - p.distance(positions[j]));
                    }
                }
            }
        }
        let wall = (p.x.abs() + radius - half).max(p.z.abs() + radius - half);
        worst.walls = worst.walls.max(radius - p.y).max(wall);
    }
    Overlap {
        spheres: worst.spheres.max(0.0),
        walls: worst.walls.max(0.0),
    }
}

/// What the untimed run saw up to one checkpoint.
#[derive(Clone, Copy, Debug)]
struct Quality {
    worst: Overlap,
    end: Overlap,
    mean_height: f64,
    /// The first step after which every sphere slept (and still sleeps).
    asleep_from: Option<usize>,
}

fn quality(engine: Which, scene: &PileScene, options: &Options) -> Vec<Quality> {
    let mut e = build(engine, scene, options);
    let mut positions = Vec::new();
    let mut worst = Overlap::default();
    let mut asleep_from = None;
    let mut out = Vec::new();
    for step in 1..=*options.steps.last().unwrap_or(&0) {
        e.step();
        e.positions(&mut positions);
        let now = overlap(&positions, &scene.pile);
        worst = worst.max(now);
        asleep_from = match (e.all_asleep(), asleep_from) {
            (true, None) => Some(step),
            (true, since) => since,
            (false, _) => None,
        };
        if options.steps.contains(&step) {
            out.push(Quality {
                worst,
                end: now,
                mean_height: positions.iter().map(|p| p.y).sum::<f64>() / positions.len() as f64,
                asleep_from,
            });
        }
    }
    out
}

/// Mean milliseconds per step from the start to each checkpoint, on a fresh
/// world (building it is not timed).
fn timed_run(engine: Which, scene: &PileScene, options: &Options) -> Vec<f64> {
    let mut e = build(engine, scene, options);
    let mut out = Vec::new();
    let start = Instant::now();
    for step in 1..=*options.steps.last().unwrap_or(&0) {
        e.step();
        if options.steps.contains(&step) {
            out.push(start.elapsed().as_secs_f64() * 1.0e3 / step as f64);
        }
    }
    std::hint::black_box(&e);
    out
}

fn main() {
    let (options, scene) = match parse_args().and_then(|o| Ok((o, load()?))) {
        Ok(loaded) => loaded,
        Err(message) => {
            eprintln!("{message}");
            std::process::exit(2);
        }
    };
    let solver = scene.scene.settings().solver;
    let on_off = |on: bool| if on { "on" } else { "off" };
    println!(
        "sphere-pile: {} spheres r = {} m, {} kg, box half width {} m; quiver {} substeps x {} \
         iterations, stack mass scaling {}, damping {}, sleeping {}; rapier3d 0.36.1, 4 \
         iterations, sleeping {}; {} repeats",
        scene.pile.count,
        scene.pile.radius,
        scene.pile.mass,
        scene.pile.half_width,
        solver.substeps,
        solver.iterations,
        scene.scene.collision().stack_mass_scaling,
        scene.scene.settings().damping,
        on_off(options.quiver_sleep),
        on_off(options.rapier_sleep),
        options.repeats,
    );
    let engines = [Which::Quiver, Which::Rapier];
    let qualities: Vec<Vec<Quality>> = engines
        .iter()
        .map(|&e| quality(e, &scene, &options))
        .collect();
    // times[engine][repeat][checkpoint]
    let mut times: Vec<Vec<Vec<f64>>> = vec![Vec::new(); engines.len()];
    for repeat in 0..options.repeats {
        for (k, &engine) in engines.iter().enumerate() {
            let run = timed_run(engine, &scene, &options);
            eprintln!("repeat {repeat}: {} {run:.3?} ms/step", engine.name());
            times[k].push(run);
        }
    }
    println!(
        "{:>6} {:<9} {:>9} {:>17} {:>22} {:>20} {:>7} {:>11}",
        "steps",
        "engine",
        "ms/step",
        "(min-max)",
        "sphere overlap (mm)",
        "wall overlap (mm)",
        "mean y",
        "all asleep"
    );
    for (c, &steps) in options.steps.iter().enumerate() {
        let at = |k: usize| -> Vec<f64> { times[k].iter().map(|run| run[c]).collect() };
        for (k, engine) in engines.iter().enumerate() {
            let (t, q) = (at(k), qualities[k][c]);
            let (lo, hi) = t.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &x| {
                (lo.min(x), hi.max(x))
            });
            println!(
                "{steps:>6} {:<9} {:>9.3} {:>17} {:>22} {:>20} {:>7.3} {:>11}",
                engine.name(),
                stats::median(&mut t.clone()),
                format!("({lo:.3}-{hi:.3})"),
                format!(
                    "{:.2} worst, {:.2} end",
                    q.worst.spheres * 1e3,
                    q.end.spheres * 1e3
                ),
                format!(
                    "{:.2} worst, {:.2} end",
                    q.worst.walls * 1e3,
                    q.end.walls * 1e3
                ),
                q.mean_height,
                q.asleep_from
                    .map_or_else(|| "-".to_owned(), |s| format!("step {s}")),
            );
        }
        let mut pairwise: Vec<f64> = at(1).iter().zip(at(0)).map(|(r, q)| r / q).collect();
        println!(
            "{steps:>6} rapier3d / quiver: {:.2} (median of the side-by-side repeats), {:.2} (of \
             the medians)",
            stats::median(&mut pairwise),
            stats::median(&mut at(1)) / stats::median(&mut at(0)),
        );
    }
}
