//! Constraint-solver throughput: distance projections per second on a 100×100
//! cloth and a 1,000-segment rope, beside a bare hand-written loop of the same
//! projection (plain order and coloured batches), so the engine's overhead is
//! measured side by side in one run.
//!
//! `cargo bench -p quiver-physics --bench constraints`

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use quiver_physics::constraints::ConstraintSet;
use quiver_physics::{
    ConstraintOrder, DVec3 as Vec3, SleepSettings, SolverKind, SolverSettings, World,
    WorldSettings, builders,
};

#[path = "support/cloth.rs"]
mod support;

use support::{ITERATIONS, bare_sweep, cloth_world};

fn distance_count(world: &World) -> u64 {
    world
        .constraints()
        .distance
        .as_ref()
        .map_or(0, |d| d.len() as u64)
}

fn bench_cloth(c: &mut Criterion) {
    let mut group = c.benchmark_group("cloth-100x100");
    group.sample_size(20);
    for (name, solver, order) in [
        (
            "gauss-seidel-batched",
            SolverKind::GaussSeidel,
            ConstraintOrder::Batched,
        ),
        (
            "gauss-seidel-sequential",
            SolverKind::GaussSeidel,
            ConstraintOrder::Sequential,
        ),
        (
            "jacobi-1-thread",
            SolverKind::Jacobi,
            ConstraintOrder::Batched,
        ),
    ] {
        let mut world = cloth_world(solver, order);
        group.throughput(Throughput::Elements(
            distance_count(&world) * u64::from(ITERATIONS),
        ));
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .expect("pool");
        group.bench_function(name, |b| {
            b.iter(|| pool.install(|| black_box(world.step())))
        });
    }
    let mut world = cloth_world(SolverKind::Jacobi, ConstraintOrder::Batched);
    group.throughput(Throughput::Elements(
        distance_count(&world) * u64::from(ITERATIONS),
    ));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("pool");
    group.bench_function("jacobi-2-threads", |b| {
        b.iter(|| pool.install(|| black_box(world.step())))
    });
    group.finish();
}

fn bench_rope(c: &mut Criterion) {
    let mut group = c.benchmark_group("rope-1000");
    for (name, order) in [
        ("gauss-seidel-batched", ConstraintOrder::Batched),
        ("gauss-seidel-sequential", ConstraintOrder::Sequential),
    ] {
        let settings = WorldSettings {
            solver: SolverSettings {
                iterations: ITERATIONS,
                order,
                ..SolverSettings::default()
            },
            ..WorldSettings::default()
        };
        let mut world = World::new(settings, 1.0 / 60.0).expect("valid settings");
        // A hanging rope comes to rest: kept awake, every step solves it.
        world
            .set_sleep_settings(SleepSettings::off())
            .expect("valid settings");
        builders::rope(
            &mut world,
            Vec3::new(0.0, 50.0, 0.0),
            Vec3::X,
            1000,
            0.05,
            0.1,
            true,
        )
        .expect("rope builds");
        for _ in 0..30 {
            world.step();
        }
        group.throughput(Throughput::Elements(
            distance_count(&world) * u64::from(ITERATIONS),
        ));
        group.bench_function(name, |b| b.iter(|| black_box(world.step())));
    }
    group.finish();
}

fn bench_bare(c: &mut Criterion) {
    let world = cloth_world(SolverKind::GaussSeidel, ConstraintOrder::Sequential);
    let plain: Vec<(u32, u32, f64)> = world
        .constraints()
        .distance
        .as_ref()
        .expect("cloth has distances")
        .constraints()
        .iter()
        .map(|c| (c.a, c.b, c.length))
        .collect();
    let batched_world = cloth_world(SolverKind::GaussSeidel, ConstraintOrder::Batched);
    let batched = batched_world
        .constraints()
        .distance
        .as_ref()
        .expect("cloth has distances")
        .solve_order()
        .iter()
        .map(|c| (c.a, c.b, c.length))
        .collect::<Vec<_>>();
    let inv_mass = world.particles().inverse_masses().to_vec();
    let mut group = c.benchmark_group("cloth-100x100-bare-loop");
    let mut relaxed = cloth_world(SolverKind::GaussSeidel, ConstraintOrder::Batched);
    group.throughput(Throughput::Elements(
        plain.len() as u64 * u64::from(ITERATIONS),
    ));
    group.bench_function("engine-relax-only", |b| {
        b.iter(|| black_box(relaxed.relax(ITERATIONS)))
    });
    let mut stepped = cloth_world(SolverKind::GaussSeidel, ConstraintOrder::Batched);
    group.bench_function("engine-step", |b| b.iter(|| black_box(stepped.step())));
    group.sample_size(20);
    group.throughput(Throughput::Elements(
        plain.len() as u64 * u64::from(ITERATIONS),
    ));
    for (name, constraints) in [("plain-order", &plain), ("batched", &batched)] {
        let mut pos = world.particles().positions().to_vec();
        group.bench_function(name, |b| {
            b.iter(|| {
                for _ in 0..ITERATIONS {
                    bare_sweep(&mut pos, &inv_mass, constraints);
                }
                black_box(&pos);
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_cloth, bench_rope, bench_bare);
criterion_main!(benches);
