//! The solver: Gauss-Seidel early stop, Jacobi convergence, the solve orders,
//! and determinism (the same scene gives the same bits, on any thread count).

mod common;

use common::{G, TestResult, add_all, bits, max_diff, positions, world_with};
use quiver_physics::{ConstraintOrder, DVec3, SolverKind, SolverSettings, World, builders};

fn solver(kind: SolverKind, order: ConstraintOrder, iterations: u32) -> SolverSettings {
    SolverSettings {
        iterations,
        solver: kind,
        order,
        ..SolverSettings::default()
    }
}

/// A 10-link chain hanging from an immovable first particle.
fn chain(settings: SolverSettings) -> Result<World, Box<dyn std::error::Error>> {
    let mut world = world_with(DVec3::new(0.0, -G, 0.0), 0.0, settings, 1.0 / 60.0);
    builders::rope(&mut world, DVec3::ZERO, DVec3::X, 10, 0.1, 0.2, true)?;
    Ok(world)
}

#[test]
fn gauss_seidel_stops_early_once_within_tolerance() -> TestResult {
    let settings = SolverSettings {
        tolerance: 1.0e-6,
        ..solver(SolverKind::GaussSeidel, ConstraintOrder::Batched, 1000)
    };
    let mut world = chain(settings)?;
    for _ in 0..30 {
        let report = world.step();
        assert!(report.converged, "{report:?}");
        assert!(report.iterations < 1000, "{report:?}");
        assert!(report.max_violation <= 1.0e-6, "{report:?}");
    }
    // Without a tolerance every iteration runs and the step never reports convergence.
    let mut world = chain(solver(SolverKind::GaussSeidel, ConstraintOrder::Batched, 7))?;
    let report = world.step();
    assert_eq!(report.iterations, 7);
    assert!(!report.converged);
    Ok(())
}

/// One step of a chain whose rods are all 30% too long, without gravity.
fn squeezed_chain_violation(settings: SolverSettings) -> Result<f64, Box<dyn std::error::Error>> {
    let mut world = world_with(DVec3::ZERO, 0.0, settings, 1.0 / 60.0);
    let p: Vec<DVec3> = (0..=12)
        .map(|i| DVec3::new(0.13 * i as f64, 0.0, 0.0))
        .collect();
    let m: Vec<f64> = (0..=12).map(|i| if i == 0 { 0.0 } else { 0.5 }).collect();
    let ids = add_all(&mut world, &p, &m);
    for pair in ids.windows(2) {
        world.add_distance(pair[0], pair[1], Some(0.1))?;
    }
    world.step();
    Ok(world.max_violation())
}

#[test]
fn jacobi_converges_as_iterations_grow() -> TestResult {
    let mut previous = f64::INFINITY;
    for iterations in [1, 4, 16, 64, 256, 1024] {
        let v = squeezed_chain_violation(solver(
            SolverKind::Jacobi,
            ConstraintOrder::Batched,
            iterations,
        ))?;
        assert!(
            v < previous,
            "{iterations} iterations: {v} (before {previous})"
        );
        previous = v;
    }
    // Measured: 5.0e-4 m left of the initial 0.03 m (Jacobi converges slowly
    // along a chain: each rod's corrections are halved, as its particles
    // have two rods each).
    assert!(previous < 1.0e-3, "1024 Jacobi iterations leave {previous}");
    Ok(())
}

#[test]
fn jacobi_settles_a_hanging_cloth() -> TestResult {
    let mut violations = Vec::new();
    for iterations in [2, 8, 32] {
        let settings = solver(SolverKind::Jacobi, ConstraintOrder::Batched, iterations);
        let mut world = world_with(DVec3::new(0.0, -G, 0.0), 0.0, settings, 1.0 / 60.0);
        let ids = builders::cloth(&mut world, DVec3::ZERO, 8, 8, 0.1, 0.05, true)?;
        world.add_pin(ids[0], None)?;
        world.add_pin(ids[7], Some(DVec3::new(0.6, 0.0, 0.0)))?;
        for _ in 0..60 {
            world.step();
        }
        common::assert_finite(&world);
        violations.push(world.max_violation());
    }
    assert!(
        violations.windows(2).all(|w| w[1] < w[0]),
        "violation by iterations 2, 8, 32: {violations:?}"
    );
    Ok(())
}

/// The seed's projection, written out independently, for order checks.
fn project(p: &mut [DVec3], w: &[f64], a: usize, b: usize, length: f64) {
    let delta = p[a] - p[b];
    let distance = delta.length();
    let correction = delta * ((distance - length) / (distance * (w[a] + w[b])));
    p[a] -= correction * w[a];
    p[b] += correction * w[b];
}

const CHAIN: [DVec3; 4] = [
    DVec3::new(0.0, 0.0, 0.0),
    DVec3::new(1.3, 0.1, 0.0),
    DVec3::new(2.2, -0.2, 0.1),
    DVec3::new(4.0, 0.0, 0.3),
];
const MASSES: [f64; 4] = [1.0, 2.0, 3.0, 4.0];

/// One step (no gravity, at rest: a pure solve) of one iteration in `order`.
fn one_iteration(order: ConstraintOrder) -> Result<Vec<DVec3>, Box<dyn std::error::Error>> {
    let mut world = world_with(
        DVec3::ZERO,
        0.0,
        solver(SolverKind::GaussSeidel, order, 1),
        0.1,
    );
    let ids = add_all(&mut world, &CHAIN, &MASSES);
    for pair in ids.windows(2) {
        world.add_distance(pair[0], pair[1], Some(1.0))?;
    }
    world.step();
    Ok(positions(&world))
}

fn by_hand(sequence: &[usize]) -> Vec<DVec3> {
    let w = MASSES.map(|m| 1.0 / m);
    let mut p = CHAIN.to_vec();
    for &i in sequence {
        project(&mut p, &w, i, i + 1, 1.0);
    }
    p
}

#[test]
fn sequential_order_is_the_insertion_order() -> TestResult {
    let engine = one_iteration(ConstraintOrder::Sequential)?;
    assert!(
        max_diff(&engine, &by_hand(&[0, 1, 2])) < 1.0e-15,
        "{engine:?}"
    );
    assert!(
        max_diff(&engine, &by_hand(&[2, 1, 0])) > 1.0e-3,
        "order matters here"
    );
    Ok(())
}

#[test]
fn most_violated_first_solves_the_worst_constraint_first() -> TestResult {
    // Violations at the start: rod 2 (0.82), rod 0 (0.30), rod 1 (0.0...).
    let engine = one_iteration(ConstraintOrder::MostViolatedFirst)?;
    let lengths: Vec<f64> = CHAIN
        .windows(2)
        .map(|w| (w[1] - w[0]).length() - 1.0)
        .collect();
    let mut sequence = vec![0, 1, 2];
    sequence.sort_by(|&a, &b| lengths[b].abs().total_cmp(&lengths[a].abs()));
    assert_eq!(sequence[0], 2, "rod 2 is the most violated: {lengths:?}");
    assert!(
        max_diff(&engine, &by_hand(&sequence)) < 1.0e-15,
        "{engine:?}"
    );
    assert!(
        max_diff(&engine, &by_hand(&[0, 1, 2])) > 1.0e-3,
        "differs from insertion order"
    );
    Ok(())
}

#[test]
fn every_order_converges_on_a_cloth() -> TestResult {
    for order in [
        ConstraintOrder::Batched,
        ConstraintOrder::Sequential,
        ConstraintOrder::MostViolatedFirst,
    ] {
        let settings = SolverSettings {
            tolerance: 1.0e-7,
            ..solver(SolverKind::GaussSeidel, order, 2000)
        };
        let mut world = world_with(DVec3::new(0.0, -G, 0.0), 0.0, settings, 1.0 / 60.0);
        let ids = builders::cloth(&mut world, DVec3::ZERO, 6, 6, 0.1, 0.05, false)?;
        world.add_pin(ids[0], None)?;
        world.add_pin(ids[5], Some(DVec3::new(0.4, 0.0, 0.0)))?;
        for _ in 0..20 {
            let report = world.step();
            assert!(report.converged, "{order:?}: {report:?}");
        }
        assert!(world.max_violation() < 1.0e-6, "{order:?}");
    }
    Ok(())
}

/// A 65×65 cloth (4,225 particles, 8,320 rods: past the parallel thresholds)
/// stepped 3 times by Jacobi inside `pool`.
fn jacobi_cloth_in(pool: &rayon::ThreadPool) -> Result<Vec<DVec3>, quiver_physics::PhysicsError> {
    pool.install(|| {
        let settings = solver(SolverKind::Jacobi, ConstraintOrder::Batched, 4);
        let mut world = world_with(DVec3::new(0.0, -G, 0.0), 0.0, settings, 1.0 / 60.0);
        let ids = builders::cloth(&mut world, DVec3::ZERO, 65, 65, 0.02, 0.01, false)?;
        world.add_pin(ids[0], None)?;
        world.add_pin(ids[64], None)?;
        for _ in 0..3 {
            world.step();
        }
        Ok(positions(&world))
    })
}

#[test]
fn jacobi_is_bit_identical_on_one_and_two_threads() -> TestResult {
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let two = rayon::ThreadPoolBuilder::new().num_threads(2).build()?;
    let a = jacobi_cloth_in(&one)?;
    let b = jacobi_cloth_in(&two)?;
    assert_eq!(bits(&a), bits(&b));
    assert!(
        max_diff(&a, &positions_at_rest()) > 1.0e-3,
        "the cloth moved"
    );
    Ok(())
}

fn positions_at_rest() -> Vec<DVec3> {
    (0..65)
        .flat_map(|j| (0..65).map(move |i| DVec3::new(i as f64 * 0.02, 0.0, j as f64 * 0.02)))
        .collect()
}

#[test]
fn the_same_scene_twice_gives_the_same_bits() -> TestResult {
    for (kind, order) in [
        (SolverKind::GaussSeidel, ConstraintOrder::Batched),
        (SolverKind::GaussSeidel, ConstraintOrder::MostViolatedFirst),
        (SolverKind::Jacobi, ConstraintOrder::Batched),
    ] {
        let run = || -> Result<Vec<DVec3>, Box<dyn std::error::Error>> {
            let mut world = world_with(
                DVec3::new(0.0, -G, 0.0),
                0.1,
                solver(kind, order, 8),
                1.0 / 60.0,
            );
            let ids = builders::cloth(&mut world, DVec3::ZERO, 8, 8, 0.1, 0.05, true)?;
            world.add_pin(ids[0], None)?;
            world.add_ground()?;
            for _ in 0..100 {
                world.step();
            }
            Ok(positions(&world))
        };
        assert_eq!(bits(&run()?), bits(&run()?), "{kind:?} {order:?}");
    }
    Ok(())
}
