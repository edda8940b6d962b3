//! Collision throughput: the sphere pile (4,096 balls of radius 0.05 m dropped
//! into an open box, 4 iterations, 60 Hz), a 10-high box pyramid, and the step
//! cost of a settled pile at 1k, 4k, 16k and 64k balls (linear scaling).
//!
//! `cargo bench -p quiver-scene --bench collisions`
//!
//! The comparison with rapier3d on the same pile is a separate crate,
//! `compare/rapier/` (see docs/PERFORMANCE.md).

use std::hint::black_box;

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use glam::DQuat;
use quiver_physics::Material;
use quiver_physics::{DVec3, SleepSettings, SolverSettings, World, WorldSettings, builders};
use quiver_scene::library;

const RADIUS: f64 = 0.05;
const MASS: f64 = 0.1;
const ITERATIONS: u32 = 4;
const PILE_STEPS: u64 = 300;

/// `balls` spheres in a jittered lattice over an open box whose half width
/// grows as √balls, so every pile has about 14 layers and only its footprint
/// grows with the count (the same scene as `compare/rapier`).
fn pile(balls: usize) -> World {
    pile_with(balls, 1)
}

/// The pile with its 4 solver passes per step as `substeps` substeps of
/// `4 / substeps` iterations (4 substeps of 1 is the structure of rapier3d's
/// "4 solver iterations").
fn pile_with(balls: usize, substeps: u32) -> World {
    let settings = WorldSettings {
        solver: SolverSettings {
            iterations: ITERATIONS / substeps,
            substeps,
            ..SolverSettings::default()
        },
        ..WorldSettings::default()
    };
    let mut world = World::new(settings, 1.0 / 60.0).expect("valid settings");
    // What stepping the pile costs: it may not sleep (the `sleeping` bench
    // measures what sleeping saves).
    world
        .set_sleep_settings(SleepSettings::off())
        .expect("valid settings");
    let half = (balls as f64 / 4096.0).sqrt();
    builders::open_box(&mut world, half, 3.0, Material::default()).expect("box");
    builders::pile(&mut world, balls, RADIUS, MASS, half, 7).expect("pile");
    world
}

/// The pile as the issue states it: 300 steps from the drop, timed as one
/// iteration on a fresh world (built outside the timing). The cost of a step
/// changes as the pile falls (few contacts), hits the floor (deep, fast
/// contacts) and settles (every ball touching ~6 others), so a window of
/// steps would measure one phase; the whole run measures them all. The
/// throughput is in steps, so criterion reports steps per second too.
fn bench_sphere_pile(c: &mut Criterion) {
    let mut group = c.benchmark_group("sphere-pile");
    group.sample_size(10);
    group.throughput(Throughput::Elements(PILE_STEPS));
    group.measurement_time(std::time::Duration::from_secs(30));
    for (name, substeps) in [
        ("4096-balls-300-steps-4-iterations", 1),
        ("4096-balls-300-steps-4-substeps-1-iteration", 4),
    ] {
        group.bench_function(name, |b| {
            b.iter_batched(
                || pile_with(4096, substeps),
                |mut world| {
                    for _ in 0..PILE_STEPS {
                        black_box(world.step());
                    }
                    world
                },
                BatchSize::PerIteration,
            )
        });
    }
    group.finish();
}

/// The built-in `pyramid` scene when the library has it; until then a local
/// 10-high pyramid of 55 boxes (half extent 0.25 m, 1 cm gaps) on a floor,
/// with the substeps and iterations that hold the ten-box stack of
/// `tests/bodies.rs` (8 × 5).
fn pyramid() -> (World, &'static str) {
    if let Ok(mut world) = library::load_scene("pyramid").and_then(|scene| scene.build()) {
        world
            .set_sleep_settings(SleepSettings::off())
            .expect("valid settings");
        return (world, "scene-library");
    }
    let mut world = builders::grounded_world(8, 5, 1.0 / 60.0).expect("valid settings");
    let (half, rows) = (0.25, 10);
    for row in 0..rows {
        let count = rows - row;
        for k in 0..count {
            let x = (k as f64 - (count - 1) as f64 / 2.0) * (2.0 * half + 0.01);
            let y = half + row as f64 * (2.0 * half + 0.001);
            world
                .add_box(
                    DVec3::new(x, y, 0.0),
                    DVec3::splat(half),
                    DQuat::IDENTITY,
                    1.0,
                    Material::default(),
                )
                .expect("box");
        }
    }
    (world, "local-10-high")
}

/// One step of the pyramid, after 60 untimed steps of settling.
fn bench_pyramid(c: &mut Criterion) {
    let (mut world, source) = pyramid();
    for _ in 0..60 {
        world.step();
    }
    let mut group = c.benchmark_group("pyramid");
    group.throughput(Throughput::Elements(world.bodies().len() as u64));
    group.bench_function(format!("step-{source}"), |b| {
        b.iter(|| black_box(world.step()))
    });
    group.finish();
}

/// One step of a settled pile (120 untimed steps first: fallen and at rest).
/// The steady state is the cost a server pays for a pile most of the time,
/// and it keeps a 64k-ball sample to seconds, where 300 steps from the drop
/// would take minutes. Throughput in balls: linear scaling means a flat
/// balls-per-second figure across the four sizes.
fn bench_scaling(c: &mut Criterion) {
    let mut group = c.benchmark_group("sphere-pile-scaling");
    group.sample_size(10);
    for balls in [1024usize, 4096, 16_384, 65_536] {
        let mut world = pile(balls);
        for _ in 0..120 {
            world.step();
        }
        group.throughput(Throughput::Elements(balls as u64));
        group.bench_function(format!("{balls}-balls-settled-step"), |b| {
            b.iter(|| black_box(world.step()))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_sphere_pile, bench_pyramid, bench_scaling);
criterion_main!(benches);
