//! Rigid-box contacts, measured: the cost per step of the `pyramid` (55 boxes,
//! the library scene's 8 × 5 with stack mass scaling 2) and of a pile of
//! 200 boxes at random orientations poured into an open box, and the pile's
//! quality (the deepest overlap of any two boxes by a separating-axis test on
//! their recovered poses, escapes, kinetic energy).
//!
//! `cargo run --release -p quiver-physics --example box_contacts -- cost [--steps N]`
//! prints one line per scene, the mean ms per step over `N` steps (after the
//! scene is built; the pile from the pour, the pyramid from rest), for runs
//! interleaved by hand against another build.
//!
//! `cargo run --release -p quiver-physics --example box_contacts -- pile [--seconds S]`
//! prints the pile's figures each second; `-- pyramid [--seconds S]
//! [--no-sleep]` the pyramid's drift (top box, worst box), kinetic energy
//! and sleeping boxes every 5 s. Asleep, a pyramid cannot drift, so
//! `--no-sleep` is what measures whether the contacts alone hold it.

use std::time::Instant;

use quiver_physics::bodies::{BodyId, box_overlap};
use quiver_physics::{DVec3, Material, ParticleId, World, WorldSettings, builders};

const PILE_BOXES: usize = 200;
const PILE_SIZE: f64 = 0.2;
const PILE_HALF_WIDTH: f64 = 1.0;
const PILE_WALL: f64 = 4.0;

fn pyramid() -> World {
    let mut world = builders::grounded_world(8, 5, 1.0 / 60.0).expect("settings");
    let mut collision = *world.collision_settings();
    collision.stack_mass_scaling = 2.0;
    world.set_collision_settings(collision).expect("collision");
    builders::pyramid(
        &mut world,
        &builders::PyramidDesc::new(DVec3::ZERO, 10, 0.5, 0.025),
        None,
    )
    .expect("pyramid");
    world
}

fn box_pile() -> (World, Vec<BodyId>) {
    let mut world = World::new(WorldSettings::stepping(4, 4), 1.0 / 60.0).expect("settings");
    let boxes = builders::box_pile(&mut world, &pile_desc(), None).expect("pile");
    (world, boxes)
}

/// The pile: 200 cubes of 0.2 m and 0.5 kg into a 2 m wide box.
fn pile_desc() -> builders::BoxPileDesc {
    builders::BoxPileDesc {
        count: PILE_BOXES,
        size: PILE_SIZE,
        mass: 0.5,
        half_width: PILE_HALF_WIDTH,
        wall_height: PILE_WALL,
        seed: 7,
        material: Material::default(),
    }
}

/// The deepest overlap of any two boxes of the pile.
fn deepest_overlap(world: &World, boxes: &[BodyId]) -> f64 {
    let poses: Vec<_> = boxes
        .iter()
        .map(|&b| world.body_pose(b).expect("rigid"))
        .collect();
    let half = DVec3::splat(PILE_SIZE / 2.0);
    let mut worst = 0.0f64;
    for i in 0..poses.len() {
        for j in i + 1..poses.len() {
            if (poses[i].position - poses[j].position).length() < PILE_SIZE * 3f64.sqrt() {
                worst = worst.max(box_overlap(&poses[i], half, &poses[j], half));
            }
        }
    }
    worst
}

fn escaped(world: &World, boxes: &[BodyId]) -> usize {
    boxes
        .iter()
        .filter(|&&b| {
            let p = world.body_pose(b).expect("rigid").position;
            !p.is_finite()
                || p.x.abs() > PILE_HALF_WIDTH
                || p.z.abs() > PILE_HALF_WIDTH
                || p.y < 0.0
        })
        .count()
}

fn ms_per_step(world: &mut World, steps: usize) -> f64 {
    let start = Instant::now();
    for _ in 0..steps {
        world.step();
    }
    start.elapsed().as_secs_f64() * 1e3 / steps as f64
}

fn number(args: &[String], name: &str, default: f64) -> f64 {
    args.iter()
        .position(|a| a == name)
        .and_then(|k| args.get(k + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("cost") => {
            let steps = number(&args, "--steps", 300.0) as usize;
            let mut world = pyramid();
            println!("pyramid {:.3} ms/step", ms_per_step(&mut world, steps));
            let (mut world, _) = box_pile();
            println!("box pile {:.3} ms/step", ms_per_step(&mut world, steps));
        }
        Some("pile") => {
            let seconds = number(&args, "--seconds", 10.0) as usize;
            let (mut world, boxes) = box_pile();
            let mut worst = 0.0f64;
            for second in 1..=seconds {
                let mut this_second = 0.0f64;
                for _ in 0..60 {
                    world.step();
                    this_second = this_second.max(deepest_overlap(&world, &boxes));
                }
                worst = worst.max(this_second);
                println!(
                    "t {second:>3} s: deepest overlap {:.4} m (this second {:.4} m, now {:.4} m), \
                     escaped {}, kinetic {:.3e} J",
                    worst,
                    this_second,
                    deepest_overlap(&world, &boxes),
                    escaped(&world, &boxes),
                    world.energy().kinetic
                );
            }
        }
        Some("pyramid") => {
            let seconds = number(&args, "--seconds", 60.0) as usize;
            let mut world = pyramid();
            if args.iter().any(|a| a == "--no-sleep") {
                let mut sleep = *world.sleep_settings();
                sleep.enabled = false;
                world.set_sleep_settings(sleep).expect("sleep settings");
            }
            let boxes: Vec<BodyId> = world.bodies().rigid_ids().collect();
            let start: Vec<DVec3> = boxes
                .iter()
                .map(|&b| world.body_pose(b).expect("rigid").position)
                .collect();
            for second in 1..=seconds {
                for _ in 0..60 {
                    world.step();
                }
                let drift = |k: usize| {
                    (world.body_pose(boxes[k]).expect("rigid").position - start[k]).length()
                };
                let worst = (0..boxes.len()).map(drift).fold(0.0, f64::max);
                if second % 5 == 0 {
                    let asleep = boxes
                        .iter()
                        .filter(|&&b| {
                            let first = world.bodies().get(b).map(|body| body.particles[0]);
                            first.is_some_and(|p| world.is_asleep(ParticleId(p)).unwrap_or(false))
                        })
                        .count();
                    println!(
                        "t {second:>3} s: top box drift {:.3} mm, worst box {:.3} mm, kinetic {:.3e} J, {asleep} of {} asleep",
                        drift(boxes.len() - 1) * 1e3,
                        worst * 1e3,
                        world.energy().kinetic,
                        boxes.len()
                    );
                }
            }
        }
        _ => eprintln!(
            "usage: box_contacts cost [--steps N] | pile [--seconds S] | pyramid [--seconds S]"
        ),
    }
}
