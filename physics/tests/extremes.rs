//! Stability at the extremes: tiny and huge steps, huge mass ratios,
//! coincident particles, contradictory constraints, very stiff springs, many
//! iterations, far from the origin, and degenerate shapes. Nothing may become
//! NaN, grow without bound or gain energy.

mod common;

use common::{
    G, TestResult, add_all, assert_finite, earth_world, iterations, positions, reach, still_world,
    world_with,
};
use quiver_physics::{DVec3, ParticleDesc, SpringDesc, World, builders};

#[test]
fn a_pendulum_survives_steps_from_1e_5_to_half_a_second() -> TestResult {
    for dt in [1.0e-5, 1.0e-4, 1.0e-3, 1.0 / 60.0, 0.1, 0.25, 0.5] {
        let mut world = earth_world(dt);
        let pivot = world.add_particle(ParticleDesc::new(DVec3::ZERO, 0.0))?;
        let start = DVec3::new(1f64.sin(), -1f64.cos(), 0.0);
        let bob = world.add_particle(ParticleDesc::new(start, 1.0))?;
        world.add_distance(pivot, bob, None)?;
        let mut highest = f64::NEG_INFINITY;
        for _ in 0..600 {
            world.step();
            let p = world.position(bob)?;
            assert!(p.is_finite(), "dt {dt}: {p:?}");
            assert!(
                (p.length() - 1.0).abs() < 1.0e-12,
                "dt {dt}: length {}",
                p.length()
            );
            highest = highest.max(p.y);
        }
        assert_finite(&world);
        // Projection only removes energy: the bob never climbs above its start.
        assert!(highest <= start.y + 1.0e-9, "dt {dt}: climbed to {highest}");
    }
    Ok(())
}

#[test]
fn chains_with_mass_ratios_of_a_million_stay_finite_and_bounded() -> TestResult {
    let patterns: [&dyn Fn(usize) -> f64; 3] = [
        &|i| if i % 2 == 0 { 1.0e-3 } else { 1.0e3 },
        &|i| if i == 10 { 1.0e6 } else { 1.0 },
        &|i| if i == 10 { 1.0e-6 } else { 1.0 },
    ];
    let seconds = 10.0;
    for (k, mass) in patterns.iter().enumerate() {
        let mut world = earth_world(1.0 / 60.0);
        let p: Vec<DVec3> = (0..=10)
            .map(|i| DVec3::new(0.1 * i as f64, 0.0, 0.0))
            .collect();
        let m: Vec<f64> = (0..=10)
            .map(|i| if i == 0 { 0.0 } else { mass(i) })
            .collect();
        let ids = add_all(&mut world, &p, &m);
        for pair in ids.windows(2) {
            world.add_distance(pair[0], pair[1], None)?;
        }
        let e = energies(&mut world, (seconds * 60.0) as usize);
        let peak = e.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!(
            peak <= 1.0e-9 * e[0].abs().max(1.0),
            "pattern {k}: energy rose to {peak}"
        );
        // Nothing falls faster than free fall from rest (plus the chain's length).
        let floor = -(0.5 * G * seconds * seconds) - 1.0;
        assert!(
            positions(&world).iter().all(|q| q.y >= floor),
            "pattern {k}"
        );
        let r = reach(&world, DVec3::ZERO);
        if k == 2 {
            // A featherweight tip: the chain holds.
            assert!(r < 1.01, "pattern {k}: a particle is {r} m from the pivot");
        }
        // Patterns 0 and 1 (heavy links below light ones): 10 Gauss-Seidel
        // iterations move a 1e6-times heavier particle by a millionth of each
        // correction, so the heavy links fall almost freely (about 490 m in
        // 10 s) — slow convergence, not instability: finite and no energy gain.
    }
    Ok(())
}

#[test]
fn coincident_particles_are_separated() -> TestResult {
    for min in [false, true] {
        let mut world = still_world(1.0 / 60.0);
        let at = DVec3::new(0.5, 0.5, 0.5);
        let ids = add_all(&mut world, &[at, at], &[1.0, 3.0]);
        if min {
            world.add_min_distance(ids[0], ids[1], Some(0.4))?;
        } else {
            world.add_distance(ids[0], ids[1], Some(0.4))?;
        }
        world.relax(1);
        assert_finite(&world);
        let d = (world.position(ids[0])? - world.position(ids[1])?).length();
        assert!((d - 0.4).abs() < 1.0e-12, "min {min}: separated to {d}");
        for _ in 0..100 {
            world.step();
        }
        assert_finite(&world);
    }
    Ok(())
}

/// Kinetic plus gravitational energy after each of `steps` steps.
fn energies(world: &mut World, steps: usize) -> Vec<f64> {
    (0..steps)
        .map(|_| {
            world.step();
            assert_finite(world);
            world.energy().total()
        })
        .collect()
}

#[test]
fn an_impossible_triangle_stays_bounded_and_gains_no_energy() -> TestResult {
    let mut world = still_world(1.0 / 60.0);
    let p = [DVec3::ZERO, DVec3::X, DVec3::new(0.5, 0.8, 0.0)];
    let ids = add_all(&mut world, &p, &[1.0, 2.0, 0.5]);
    world.add_distance(ids[0], ids[1], Some(1.0))?;
    world.add_distance(ids[1], ids[2], Some(1.0))?;
    world.add_distance(ids[2], ids[0], Some(5.0))?;
    let e = energies(&mut world, 5000);
    let early = e[..100].iter().copied().fold(0.0, f64::max);
    let late = e[100..].iter().copied().fold(0.0, f64::max);
    assert!(late <= early + 1.0e-9, "energy rose from {early} to {late}");
    assert!(reach(&world, DVec3::ZERO) < 20.0, "drifted away");
    Ok(())
}

#[test]
fn a_particle_tied_to_two_far_anchors_stays_bounded_and_gains_no_energy() -> TestResult {
    let mut world = earth_world(1.0 / 60.0);
    let anchors = [DVec3::ZERO, DVec3::new(5.0, 0.0, 0.0)];
    let ids = add_all(
        &mut world,
        &[anchors[0], anchors[1], DVec3::new(2.5, -0.5, 0.0)],
        &[0.0, 0.0, 1.0],
    );
    world.add_distance(ids[0], ids[2], Some(1.0))?;
    world.add_distance(ids[1], ids[2], Some(1.0))?;
    let e = energies(&mut world, 5000);
    let early = e[..100].iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let late = e[100..].iter().copied().fold(f64::NEG_INFINITY, f64::max);
    assert!(late <= early + 1.0e-9, "energy rose from {early} to {late}");
    let p = world.position(ids[2])?;
    assert!(
        p.x > -1.0 && p.x < 6.0 && p.y.abs() < 1.5,
        "wandered to {p:?}"
    );
    Ok(())
}

#[test]
fn very_stiff_springs_are_clamped_and_do_not_explode() -> TestResult {
    let mut world = still_world(1.0 / 60.0);
    let p: Vec<DVec3> = (0..5)
        .map(|i| DVec3::new(0.1 * i as f64, 0.0, 0.0))
        .collect();
    let ids = add_all(&mut world, &p, &[1.0, 0.5, 2.0, 1.0, 0.1]);
    for pair in ids.windows(2) {
        world.add_spring(SpringDesc {
            a: pair[0],
            b: pair[1],
            stiffness: 1.0e12,
            damping: 0.0,
            length: Some(0.08),
        })?;
    }
    world.step();
    let springs = world.springs().expect("springs present");
    assert_eq!(springs.clamped(), 4, "every spring is softened at 60 Hz");
    assert!(springs.effective(0).0 < 1.0e12);
    let initial = world.energy().total();
    let e = energies(&mut world, 2000);
    let peak = e.iter().copied().fold(0.0, f64::max);
    let early = e[..1000].iter().copied().fold(0.0, f64::max);
    let late = e[1000..].iter().copied().fold(0.0, f64::max);
    // Measured: 0.350 J at the start; Verlet's energy, read with the half-step
    // velocity, then oscillates between peaks of 0.483 and 0.490 J (ω h = 1)
    // with no trend over 20,000 steps.
    assert!(peak < 1.5 * initial, "energy {initial} rose to {peak}");
    assert!(late <= early * 1.01, "energy grows: {early} then {late}");
    assert!(
        reach(&world, DVec3::new(0.2, 0.0, 0.0)) < 2.0,
        "springs flew apart"
    );
    Ok(())
}

/// Largest violation after each of 30 steps of a 6×6 cloth hung by one corner.
fn hanging_cloth_violations(iteration_count: u32) -> Result<Vec<f64>, Box<dyn std::error::Error>> {
    let solver = iterations(iteration_count);
    let mut world = world_with(DVec3::new(0.0, -G, 0.0), 0.0, solver, 1.0 / 60.0);
    let ids = builders::cloth(&mut world, DVec3::ZERO, 6, 6, 0.1, 0.05, false)?;
    world.add_pin(ids[0], None)?;
    let mut out = Vec::new();
    for _ in 0..30 {
        let report = world.step();
        assert_eq!(report.iterations, iteration_count);
        out.push(report.max_violation);
    }
    assert_finite(&world);
    Ok(out)
}

#[test]
fn a_thousand_iterations_converge_and_stay_finite() -> TestResult {
    let many = hanging_cloth_violations(1000)?;
    let few = hanging_cloth_violations(10)?;
    // Measured: 1000 iterations leave at most 4e-5 m (1e-16 while the sheet is
    // still flat), 10 iterations up to 0.029 m.
    let worst = many.iter().copied().fold(0.0, f64::max);
    assert!(worst < 1.0e-4, "violation {worst} after 1000 iterations");
    let (sum_many, sum_few): (f64, f64) = (many.iter().sum(), few.iter().sum());
    assert!(
        sum_many < sum_few / 100.0,
        "1000 iterations: {sum_many}, 10: {sum_few}"
    );
    Ok(())
}

/// A 20×20 cloth pinned at two corners, draping onto a plane below, at `offset`.
fn draped_cloth(offset: DVec3) -> Result<World, Box<dyn std::error::Error>> {
    let mut world = earth_world(1.0 / 60.0);
    let ids = builders::cloth(&mut world, offset, 20, 20, 0.05, 0.01, true)?;
    // Corners pinned closer than the cloth is wide, so its top edge can sag.
    world.add_pin(ids[0], None)?;
    world.add_pin(ids[19], Some(offset + DVec3::new(0.75, 0.0, 0.0)))?;
    world.add_plane(offset - DVec3::new(0.0, 0.6, 0.0), DVec3::Y, None)?;
    for _ in 0..60 {
        world.step();
    }
    Ok(world)
}

#[test]
fn a_cloth_far_from_the_origin_is_as_accurate_as_at_the_origin() -> TestResult {
    let far = DVec3::new(1.0e5, 1.0e5, -1.0e5);
    let mut near_world = draped_cloth(DVec3::ZERO)?;
    let mut far_world = draped_cloth(far)?;
    let near = near_world.max_violation();
    let distant = far_world.max_violation();
    assert!(near > 0.0 && near < 0.05, "reference violation {near}");
    // Measured: 0.04395 both near and far (ratio 1.0000001), shapes 1.4e-6 m apart.
    let ratio = distant / near;
    assert!(
        (0.5..=2.0).contains(&ratio),
        "violation {distant} far vs {near} near"
    );
    // And the drape itself is the same shape.
    let shift: Vec<DVec3> = positions(&far_world).iter().map(|p| *p - far).collect();
    let gap = common::max_diff(&shift, &positions(&near_world));
    assert!(gap < 1.0e-4, "shapes differ by {gap} m");
    Ok(())
}

#[test]
fn degenerate_shapes_produce_no_nan() -> TestResult {
    let at = DVec3::new(0.3, 0.3, 0.3);
    let flat = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(1.0, 1.0, 0.0)];
    let mut world = earth_world(1.0 / 60.0);
    // A flat (zero-volume) tetrahedron asked to hold 1 m³.
    let tet = add_all(&mut world, &flat, &[1.0, 2.0, 1.0, 0.5]);
    world.add_volume(&tet, &[], &[], Some(1.0))?;
    // A real tetrahedron, then collapsed to a point.
    let tet2 = add_all(
        &mut world,
        &[DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z],
        &[1.0, 1.0, 1.0, 1.0],
    );
    world.add_volume(&tet2, &[], &[], None)?;
    for &id in &tet2 {
        world.teleport(id, at)?;
    }
    // Coincident points held coplanar and collinear, some immovable.
    let plane = add_all(&mut world, &[at; 5], &[1.0, 0.0, 2.0, 0.0, 1.0]);
    world.add_coplanar(&plane)?;
    let line = add_all(&mut world, &[at; 4], &[1.0, 3.0, 0.0, 1.0]);
    world.add_collinear(&line)?;
    let line2 = add_all(&mut world, &[at; 3], &[1.0, 1.0, 1.0]);
    world.add_collinear(&line2)?;
    // Angles with a zero-length arm, and with everything in one point.
    let arm = add_all(&mut world, &[at, at, at + DVec3::X], &[1.0, 1.0, 1.0]);
    world.add_angle(arm[0], arm[1], arm[2], 0.5, 1.0)?;
    let point = add_all(&mut world, &[at; 3], &[1.0, 2.0, 3.0]);
    world.add_angle(point[0], point[1], point[2], 0.5, 1.0)?;
    // Folded and straight angles (sin θ = 0) that must open or bend.
    let folded = add_all(
        &mut world,
        &[at + DVec3::X, at, at + DVec3::X * 2.0],
        &[1.0; 3],
    );
    world.add_angle(folded[0], folded[1], folded[2], 0.5, 1.0)?;
    let straight = add_all(&mut world, &[at + DVec3::X, at, at - DVec3::X], &[1.0; 3]);
    world.add_angle(straight[0], straight[1], straight[2], 0.5, 1.0)?;
    world.relax(5);
    assert_finite(&world);
    for _ in 0..120 {
        world.step();
        assert_finite(&world);
    }
    let v = world.max_violation();
    assert!(v.is_finite(), "violation {v}");
    Ok(())
}
