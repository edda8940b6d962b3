//! Rigid-box contacts, measured: the cost per step of the `pyramid` (55 boxes,
//! the library scene's 8 × 5 with stack mass scaling 5.6) and of a pile of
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
//! prints the pile's figures each second.

use std::time::Instant;

use quiver_physics::{
    DQuat, DVec3, Material, Shape, SolverSettings, World, WorldSettings, bodies::BodyId, builders,
};

/// The pile: 200 cubes of 0.2 m and 0.5 kg, 8 layers of 5 × 5 at 0.36 m
/// pitch, jittered and turned at random (fixed seed), into a 2 m wide box.
const PILE_BOXES: usize = 200;
const PILE_SIZE: f64 = 0.2;
const PILE_HALF_WIDTH: f64 = 1.0;
const PILE_WALL: f64 = 4.0;

fn pyramid() -> World {
    let settings = WorldSettings {
        solver: SolverSettings {
            iterations: 5,
            substeps: 8,
            ..SolverSettings::default()
        },
        ..WorldSettings::default()
    };
    let mut world = World::new(settings, 1.0 / 60.0).expect("settings");
    let mut collision = *world.collision_settings();
    collision.stack_mass_scaling = 5.6;
    world.set_collision_settings(collision).expect("collision");
    world
        .add_collider(
            Shape::HalfSpace {
                point: DVec3::ZERO,
                normal: DVec3::Y,
            },
            Material::default(),
        )
        .expect("ground");
    builders::pyramid(
        &mut world,
        &builders::PyramidDesc {
            base: DVec3::ZERO,
            levels: 10,
            size: 0.5,
            gap: 0.025,
            mass: 1.0,
            material: Material::default(),
        },
        None,
    )
    .expect("pyramid");
    world
}

/// A xorshift stream in [-0.5, 0.5).
struct Stream(u64);

impl Stream {
    fn next(&mut self) -> f64 {
        let s = &mut self.0;
        *s ^= *s << 13;
        *s ^= *s >> 7;
        *s ^= *s << 17;
        (*s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

fn box_pile() -> (World, Vec<BodyId>) {
    let settings = WorldSettings {
        solver: SolverSettings {
            iterations: 4,
            substeps: 4,
            ..SolverSettings::default()
        },
        ..WorldSettings::default()
    };
    let mut world = World::new(settings, 1.0 / 60.0).expect("settings");
    builders::open_box(&mut world, PILE_HALF_WIDTH, PILE_WALL, Material::default())
        .expect("open box");
    let mut random = Stream(0x9E37_79B9_7F4A_7C15);
    let pitch = 0.36;
    let mut boxes = Vec::new();
    for k in 0..PILE_BOXES {
        let (i, j, layer) = (k % 5, (k / 5) % 5, k / 25);
        let jitter = DVec3::new(random.next(), random.next(), random.next()) * 0.04;
        let centre = DVec3::new(
            (i as f64 - 2.0) * pitch,
            0.5 + layer as f64 * pitch,
            (j as f64 - 2.0) * pitch,
        ) + jitter;
        let axis = DVec3::new(random.next(), random.next(), random.next()).normalize_or(DVec3::X);
        let rotation = DQuat::from_axis_angle(axis, (random.next() + 0.5) * std::f64::consts::PI);
        boxes.push(
            world
                .add_box(
                    centre,
                    DVec3::splat(PILE_SIZE / 2.0),
                    rotation,
                    0.5,
                    Material::default(),
                )
                .expect("box"),
        );
    }
    (world, boxes)
}

/// How deep two cubes of half size `half` at `a` and `b` overlap: the
/// smallest overlap of their projections over the 15 axes of the
/// separating-axis test (0 when some axis separates them).
fn cube_overlap(a: (DVec3, DQuat), b: (DVec3, DQuat), half: f64) -> f64 {
    let axes_a = [a.1 * DVec3::X, a.1 * DVec3::Y, a.1 * DVec3::Z];
    let axes_b = [b.1 * DVec3::X, b.1 * DVec3::Y, b.1 * DVec3::Z];
    let mut axes: Vec<DVec3> = axes_a.iter().chain(&axes_b).copied().collect();
    for u in axes_a {
        for v in axes_b {
            let c = u.cross(v);
            if c.length() > 1e-9 {
                axes.push(c.normalize());
            }
        }
    }
    let radius =
        |axes: &[DVec3; 3], n: DVec3| axes.iter().map(|e| e.dot(n).abs() * half).sum::<f64>();
    axes.iter()
        .map(|&n| radius(&axes_a, n) + radius(&axes_b, n) - (a.0 - b.0).dot(n).abs())
        .fold(f64::INFINITY, f64::min)
        .max(0.0)
}

/// The deepest overlap of any two boxes of the pile.
fn deepest_overlap(world: &World, boxes: &[BodyId]) -> f64 {
    let poses: Vec<(DVec3, DQuat)> = boxes
        .iter()
        .map(|&b| {
            let p = world.body_pose(b).expect("rigid");
            (p.position, p.orientation)
        })
        .collect();
    let mut worst = 0.0f64;
    for i in 0..poses.len() {
        for j in i + 1..poses.len() {
            if (poses[i].0 - poses[j].0).length() < PILE_SIZE * 3f64.sqrt() {
                worst = worst.max(cube_overlap(poses[i], poses[j], PILE_SIZE / 2.0));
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
        _ => eprintln!("usage: box_contacts cost [--steps N] | pile [--seconds S]"),
    }
}
