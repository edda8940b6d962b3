//! Changing the step (`set_dt`, or substeps through `set_solver`) keeps every
//! velocity `(p - p_old) / h`: the seed's correction of the previous positions.

mod common;

use common::{G, Rng, TestResult, earth_world, still_world};
use quiver_physics::{DVec3, ParticleDesc, ParticleId, SolverSettings, World};

fn relative(a: DVec3, b: DVec3) -> f64 {
    (a - b).length() / b.length()
}

/// Three particles with different velocities, falling.
fn movers(world: &mut World) -> Result<Vec<ParticleId>, Box<dyn std::error::Error>> {
    let descs = [
        ParticleDesc::new(DVec3::new(0.3, 1.0, -0.2), 1.0).with_velocity(DVec3::new(2.0, 5.0, 0.0)),
        ParticleDesc::new(DVec3::new(-0.5, 0.2, 0.7), 3.0)
            .with_velocity(DVec3::new(-1.0, 0.5, 4.0)),
        ParticleDesc::new(DVec3::new(0.1, -0.4, 0.9), 0.2)
            .with_velocity(DVec3::new(0.0, -7.0, 0.3)),
    ];
    descs
        .iter()
        .map(|d| world.add_particle(*d).map_err(Into::into))
        .collect()
}

#[test]
fn velocity_survives_a_sequence_of_dt_changes() -> TestResult {
    let mut world = earth_world(1.0 / 60.0);
    let ids = movers(&mut world)?;
    for dt in [1.0 / 20.0, 1.0 / 144.0, 1.0 / 60.0] {
        for _ in 0..5 {
            world.step();
        }
        let before: Vec<DVec3> = world.velocities();
        let positions = world.particles().positions().to_vec();
        world.set_dt(dt)?;
        assert_eq!(world.dt(), dt);
        assert_eq!(
            world.particles().positions(),
            positions.as_slice(),
            "positions kept"
        );
        for (&id, v) in ids.iter().zip(&before) {
            let error = relative(world.velocity(id)?, *v);
            assert!(error < 1.0e-12, "dt {dt}: velocity error {error}");
        }
    }
    Ok(())
}

#[test]
fn velocity_survives_a_thousand_changes_in_a_row() -> TestResult {
    let mut world = earth_world(1.0 / 60.0);
    let ids = movers(&mut world)?;
    world.step();
    let before = world.velocities();
    let mut rng = Rng::new(1);
    for _ in 0..1000 {
        world.set_dt(rng.range(1.0e-4, 0.2))?;
    }
    world.set_dt(1.0 / 60.0)?;
    for (&id, v) in ids.iter().zip(&before) {
        let error = relative(world.velocity(id)?, *v);
        assert!(error < 1.0e-12, "velocity error {error} after 1000 changes");
    }
    Ok(())
}

#[test]
fn without_the_correction_the_velocity_would_scale_by_dt_over_dt_new() -> TestResult {
    let mut world = still_world(1.0 / 60.0);
    let v0 = DVec3::new(1.0, 2.0, -0.5);
    let id = world.add_particle(ParticleDesc::new(DVec3::ZERO, 1.0).with_velocity(v0))?;
    world.step();
    let (dt, dt_new) = (world.dt(), 1.0 / 20.0);
    let p = world.position(id)?;
    let p_old = world.particles().previous_positions()[id.index()];
    world.set_dt(dt_new)?;
    // What a world that kept p_old would read as its velocity.
    let naive = (p - p_old) / dt_new;
    assert!(relative(naive, v0 * (dt / dt_new)) < 1.0e-12);
    assert!(
        relative(world.velocity(id)?, v0) < 1.0e-12,
        "engine keeps v"
    );
    assert!(
        relative(naive, v0) > 0.5,
        "the naive velocity is 3x too small"
    );
    Ok(())
}

/// Ballistic flight of one particle for `seconds`, changing dt by `schedule`
/// (step index at which to switch, new dt). Returns the final position.
fn fly(
    schedule: &[(usize, f64)],
    steps: usize,
    correct: bool,
) -> Result<(DVec3, f64), Box<dyn std::error::Error>> {
    let mut world = earth_world(1.0 / 60.0);
    let id = world.add_particle(
        ParticleDesc::new(DVec3::ZERO, 1.0).with_velocity(DVec3::new(3.0, 10.0, 0.0)),
    )?;
    for step in 0..steps {
        if let Some(&(_, dt)) = schedule.iter().find(|(at, _)| *at == step) {
            let naive = world.velocity(id)? * (world.dt() / dt);
            world.set_dt(dt)?;
            if !correct {
                // Simulate an engine without the seed's correction.
                world.set_velocity(id, naive)?;
            }
        }
        world.step();
    }
    Ok((world.position(id)?, world.time()))
}

#[test]
fn ballistic_flight_with_dt_changes_stays_on_the_parabola() -> TestResult {
    let schedule = [(30, 1.0 / 20.0), (40, 1.0 / 144.0), (184, 1.0 / 60.0)];
    let (p, t) = fly(&schedule, 214, true)?;
    let g = DVec3::new(0.0, -G, 0.0);
    let exact = DVec3::new(3.0, 10.0, 0.0) * t + g * (0.5 * t * t);
    // Verlet's velocity is the mean over the last step; keeping it across a
    // change of h from h to h' shifts the later flight by g (h' - h) / 2 per
    // second, which is the whole error (free fall is otherwise exact).
    let times = [0.5, 0.5 + 10.0 / 20.0, 0.5 + 10.0 / 20.0 + 144.0 / 144.0];
    let steps = [
        (1.0 / 60.0, 1.0 / 20.0),
        (1.0 / 20.0, 1.0 / 144.0),
        (1.0 / 144.0, 1.0 / 60.0),
    ];
    let predicted: DVec3 = times
        .iter()
        .zip(steps)
        .map(|(&at, (h, h_new))| g * (0.5 * (h_new - h) * (t - at)))
        .sum();
    assert!((t - 2.5).abs() < 1.0e-9, "flight time {t}");
    let offset = p - exact;
    assert!(
        (offset - predicted).length() < 1.0e-9,
        "offset {offset:?}, predicted {predicted:?}"
    );

    let (reference, _) = fly(&[], 150, true)?;
    let (naive, _) = fly(&schedule, 214, false)?;
    let corrected_error = (p - reference).length();
    let naive_error = (naive - reference).length();
    assert!(
        corrected_error < 0.2,
        "with the correction: {corrected_error} m"
    );
    assert!(
        naive_error > 10.0 * corrected_error,
        "without it {naive_error} m, with it {corrected_error} m"
    );
    Ok(())
}

/// A 1 m pendulum swinging from 0.5 rad; returns the bob after 3 s.
fn swing(changes: &[f64]) -> Result<DVec3, Box<dyn std::error::Error>> {
    let mut world = earth_world(1.0 / 120.0);
    let pivot = world.add_particle(ParticleDesc::new(DVec3::ZERO, 0.0))?;
    let bob = world.add_particle(ParticleDesc::new(
        DVec3::new(0.5f64.sin(), -0.5f64.cos(), 0.0),
        1.0,
    ))?;
    world.add_distance(pivot, bob, None)?;
    let mut next = 0;
    while world.time() < 3.0 - 1.0e-9 {
        if !changes.is_empty() && world.step_count().is_multiple_of(40) {
            world.set_dt(changes[next % changes.len()])?;
            next += 1;
        }
        let remaining = 3.0 - world.time();
        if remaining < world.dt() - 1.0e-12 {
            world.set_dt(remaining)?;
        }
        world.step();
    }
    assert!((world.time() - 3.0).abs() < 1.0e-9);
    Ok(world.position(bob)?)
}

#[test]
fn pendulum_with_dt_changes_follows_the_constant_dt_run() -> TestResult {
    let reference = swing(&[])?;
    let changed = swing(&[1.0 / 60.0, 1.0 / 240.0, 1.0 / 120.0, 1.0 / 90.0])?;
    let gap = (changed - reference).length();
    // Measured: 2.6 cm apart after 3 s, against 5.4 cm (1/60 s) and 3.0 cm
    // (1/240 s) for runs that never change dt.
    // The integration error at these rates: runs that never change dt, at the
    // coarsest and finest rate used, differ from the reference by this much.
    let coarse = (swing(&[1.0 / 60.0])? - reference).length();
    let fine = (swing(&[1.0 / 240.0])? - reference).length();
    assert!(
        gap < coarse.max(fine),
        "trajectories {gap} m apart (integration error {coarse} m)"
    );
    assert!((changed.length() - 1.0).abs() < 1.0e-9, "rod length kept");
    Ok(())
}

#[test]
fn changing_substeps_keeps_velocity() -> TestResult {
    let mut world = earth_world(1.0 / 60.0);
    let ids = movers(&mut world)?;
    world.step();
    for substeps in [4, 1, 7, 2] {
        let before = world.velocities();
        world.set_solver(SolverSettings {
            substeps,
            ..SolverSettings::default()
        })?;
        assert_eq!(world.substep_dt(), world.dt() / f64::from(substeps));
        for (&id, v) in ids.iter().zip(&before) {
            let error = relative(world.velocity(id)?, *v);
            assert!(
                error < 1.0e-12,
                "substeps {substeps}: velocity error {error}"
            );
        }
        world.step();
    }
    Ok(())
}
