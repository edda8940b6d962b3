//! Changing the step (`set_dt`, or substeps through `set_solver`). With the
//! default correction, `DtCorrection::Trajectory`, a particle under a constant
//! acceleration keeps its exact trajectory and every `velocity_now` is kept;
//! the seed's formula alone, `DtCorrection::Seed`, keeps the mean velocity of
//! the last step and so is off by `a (h' - h) / 2` after each change.

mod common;

use common::{G, Rng, TestResult, earth_world, still_world};
use quiver_physics::{
    DQuat, DVec3, DtCorrection, Material, ParticleDesc, ParticleId, SolverSettings, SpringDesc,
    World, WorldSettings, builders,
};

type Result<T> = std::result::Result<T, Box<dyn std::error::Error>>;

const GRAVITY: DVec3 = DVec3::new(0.0, -G, 0.0);

fn relative(a: DVec3, b: DVec3) -> f64 {
    (a - b).length() / b.length()
}

/// A world under standard gravity that changes its step with `correction`.
fn world_with(dt: f64, correction: DtCorrection) -> World {
    let settings = WorldSettings {
        dt_correction: correction,
        ..WorldSettings::default()
    };
    World::new(settings, dt).expect("valid test settings")
}

/// Three particles with different velocities, falling.
fn movers(world: &mut World) -> Result<Vec<ParticleId>> {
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
fn a_change_of_step_keeps_velocity_now_or_with_the_seed_the_mean_velocity() -> TestResult {
    for correction in [DtCorrection::Trajectory, DtCorrection::Seed] {
        let mut world = world_with(1.0 / 60.0, correction);
        let ids = movers(&mut world)?;
        for dt in [1.0 / 6.0, 1.0 / 144.0, 1.0 / 60.0, 1.0 / 600.0] {
            for _ in 0..5 {
                world.step();
            }
            let kept = |w: &World| match correction {
                DtCorrection::Trajectory => w.velocities_now(),
                DtCorrection::Seed => w.velocities(),
            };
            let before = kept(&world);
            let positions = world.particles().positions().to_vec();
            world.set_dt(dt)?;
            assert_eq!(world.dt(), dt);
            assert_eq!(world.particles().positions(), positions.as_slice());
            for (v, b) in kept(&world).iter().zip(&before) {
                let error = relative(*v, *b);
                assert!(error < 1.0e-12, "{correction:?} dt {dt}: error {error}");
            }
        }
        assert_eq!(ids.len(), 3);
    }
    Ok(())
}

#[test]
fn velocity_now_survives_a_thousand_changes_in_a_row() -> TestResult {
    let mut world = earth_world(1.0 / 60.0);
    movers(&mut world)?;
    world.step();
    let before = world.velocities_now();
    let mut rng = Rng::new(1);
    for _ in 0..1000 {
        world.set_dt(rng.range(1.0e-4, 0.2))?;
    }
    world.set_dt(1.0 / 60.0)?;
    for (v, b) in world.velocities_now().iter().zip(&before) {
        let error = relative(*v, *b);
        assert!(error < 1.0e-11, "velocity error {error} after 1000 changes");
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

/// A thrown particle under gravity and one pushed by a constant external
/// force (no gravity on it: a counter-force), flown through `schedule`; every
/// entry is a step count and then a list of changes made in a row
/// (`Err(substeps)` or `Ok(dt)`). Returns the largest distance of either from
/// its closed-form trajectory and the largest error of `velocity_now`.
fn fly_through(
    schedule: &[(usize, Vec<std::result::Result<f64, u32>>)],
    correction: DtCorrection,
) -> Result<(f64, f64)> {
    let mut world = world_with(1.0 / 60.0, correction);
    let (v0, push) = (DVec3::new(3.0, 10.0, -1.0), DVec3::new(0.5, 0.0, 2.0));
    let thrown = world.add_particle(ParticleDesc::new(DVec3::ZERO, 1.0).with_velocity(v0))?;
    let start = DVec3::new(0.0, 5.0, 0.0);
    let pushed = world.add_particle(ParticleDesc::new(start, 2.0))?;
    // The pushed particle was encoded at rest under gravity; make it start at
    // rest under its own constant acceleration `push`.
    world.set_velocity(pushed, -push * (0.5 * world.substep_dt()))?;
    let force = (push - GRAVITY) * 2.0;
    let (mut worst, mut worst_velocity) = (0.0f64, 0.0f64);
    for (steps, changes) in schedule {
        for _ in 0..*steps {
            world.apply_force(pushed, force)?;
            world.step();
            let t = world.time();
            let exact = [
                (thrown, v0 * t + GRAVITY * (0.5 * t * t), v0 + GRAVITY * t),
                (pushed, start + push * (0.5 * t * t), push * t),
            ];
            for (id, p, v) in exact {
                worst = worst.max((world.position(id)? - p).length());
                worst_velocity = worst_velocity.max((world.velocity_now(id)? - v).length());
            }
        }
        for change in changes {
            match *change {
                Ok(dt) => world.set_dt(dt)?,
                Err(substeps) => world.set_solver(SolverSettings {
                    substeps,
                    ..world.settings().solver
                })?,
            }
        }
    }
    Ok((worst, worst_velocity))
}

#[test]
fn free_fall_is_exact_after_any_schedule_of_changes() -> TestResult {
    const STEPS: [f64; 5] = [1.0 / 6.0, 1.0 / 20.0, 1.0 / 60.0, 1.0 / 144.0, 1.0 / 600.0];
    let mut rng = Rng::new(16);
    let (mut exact, mut seed) = (0.0f64, 0.0f64);
    for _ in 0..20 {
        let mut schedule = Vec::new();
        for _ in 0..12 {
            let steps = 1 + (rng.unit() * 20.0) as usize;
            let changes = (0..1 + (rng.unit() * 3.0) as usize)
                .map(|_| {
                    if rng.unit() < 0.3 {
                        Err(1 + (rng.unit() * 8.0) as u32)
                    } else {
                        Ok(STEPS[(rng.unit() * 5.0) as usize % 5])
                    }
                })
                .collect();
            schedule.push((steps, changes));
        }
        let (position, velocity) = fly_through(&schedule, DtCorrection::Trajectory)?;
        assert!(position < 1.0e-6, "{position} m off the parabola");
        assert!(velocity < 1.0e-6, "{velocity} m/s off");
        exact = exact.max(position);
        seed = seed.max(fly_through(&schedule, DtCorrection::Seed)?.0);
    }
    println!(
        "free fall through 20 schedules: {exact:.1e} m off, with the seed's formula {seed:.2} m"
    );
    assert!(
        seed > 0.1,
        "the seed's formula alone is first-order: {seed} m"
    );
    Ok(())
}

/// The error of the last step's mean velocity `(p_n - p_{n-1}) / h` against the
/// closed form's mean over the same interval.
fn mean_velocity_error(
    world: &World,
    id: ParticleId,
    exact: &dyn Fn(f64) -> DVec3,
) -> Result<DVec3> {
    let (t, h) = (world.time(), world.dt());
    Ok(world.velocity(id)? - (exact(t) - exact(t - h)) / h)
}

/// A particle with a closed-form trajectory: how to add it, and where it is
/// at time `t`.
struct Motion<'a> {
    add: &'a dyn Fn(&mut World) -> Result<ParticleId>,
    exact: &'a dyn Fn(f64) -> DVec3,
}

/// How much one change of step from `from` to `to` (after a second at
/// `from`) changes the error of the mean velocity: the velocity jump.
fn velocity_jump(from: f64, to: f64, correction: DtCorrection, motion: &Motion) -> Result<f64> {
    let mut world = world_with(from, correction);
    let id = (motion.add)(&mut world)?;
    while world.time() < 1.0 - 1.0e-9 {
        world.step();
    }
    let before = mean_velocity_error(&world, id, motion.exact)?;
    world.set_dt(to)?;
    world.step();
    let after = mean_velocity_error(&world, id, motion.exact)?;
    Ok((after - before).length())
}

#[test]
fn velocity_is_continuous_across_tenfold_changes_both_ways() -> TestResult {
    let v0 = DVec3::new(2.0, 4.0, 0.0);
    let thrown = Motion {
        add: &|w| Ok(w.add_particle(ParticleDesc::new(DVec3::ZERO, 1.0).with_velocity(v0))?),
        exact: &|t| v0 * t + GRAVITY * (0.5 * t * t),
    };
    // A 1 kg bob on a 4 N/m spring (ω = 2 rad/s) from an anchor raised by the
    // spring's sag under gravity: x(t) = cos(ω t) about the origin.
    let (k, omega) = (4.0, 2.0);
    let sprung = Motion {
        add: &|w| {
            let anchor = w.add_particle(ParticleDesc::new(DVec3::new(0.0, G / k, 0.0), 0.0))?;
            let bob = w.add_particle(ParticleDesc::new(DVec3::X, 1.0))?;
            w.add_spring(SpringDesc {
                a: anchor,
                b: bob,
                stiffness: k,
                damping: 0.0,
                length: Some(0.0),
            })?;
            Ok(bob)
        },
        exact: &|t| DVec3::X * (omega * t).cos(),
    };
    let cases = [
        ("fall", 60.0, 6.0, &thrown),
        ("fall", 6.0, 60.0, &thrown),
        ("fall", 600.0, 60.0, &thrown),
        ("fall", 60.0, 600.0, &thrown),
        ("spring", 600.0, 60.0, &sprung),
        ("spring", 60.0, 600.0, &sprung),
    ];
    for (label, from, to, motion) in cases {
        let (from_h, to_h) = (1.0 / from, 1.0 / to);
        let jump = velocity_jump(from_h, to_h, DtCorrection::Trajectory, motion)?;
        let seed = velocity_jump(from_h, to_h, DtCorrection::Seed, motion)?;
        println!(
            "{label} {from} -> {to} Hz: velocity jump {jump:.1e} m/s, with the seed's formula {seed:.1e} m/s"
        );
        assert!(jump < 0.01, "{label} {from} -> {to} Hz: {jump} m/s");
        assert!(seed > 3.0 * jump.max(1.0e-3), "{label}: seed {seed} m/s");
    }
    Ok(())
}

/// A 1 m, 1 kg pendulum released at 60° in a world at step `h`.
fn pendulum(h: f64, correction: DtCorrection) -> Result<(World, ParticleId)> {
    let mut world = world_with(h, correction);
    let pivot = world.add_particle(ParticleDesc::new(DVec3::ZERO, 0.0))?;
    let angle = 60f64.to_radians();
    let start = DVec3::new(angle.sin(), -angle.cos(), 0.0);
    let bob = world.add_particle(ParticleDesc::new(start, 1.0))?;
    world.add_distance(pivot, bob, None)?;
    Ok((world, bob))
}

/// The bob's velocity across the rod: the motion along the circle. (Along
/// the rod `velocity_now` reads the rod's pull times `h / 2`, not motion.)
fn swing_velocity(world: &World, bob: ParticleId) -> Result<DVec3> {
    let (v, p) = (world.velocity_now(bob)?, world.position(bob)?);
    Ok(v - p * (v.dot(p) / p.length_squared()))
}

fn pendulum_energy(world: &World, bob: ParticleId) -> Result<f64> {
    Ok(0.5 * swing_velocity(world, bob)?.length_squared() + G * world.position(bob)?.y)
}

/// The pendulum's energy over 0.5 s after a change of step from `from` to
/// `to` at 0.6 s (mid-swing), against a pendulum built at `to` from the same
/// position and velocity: the largest difference (J).
fn energy_after_a_change(from: f64, to: f64, correction: DtCorrection) -> Result<f64> {
    let (mut world, bob) = pendulum(from, correction)?;
    while world.time() < 0.6 - 1.0e-9 {
        world.step();
    }
    let (mut fresh, fresh_bob) = pendulum(to, correction)?;
    let position = world.position(bob)?;
    fresh.teleport(fresh_bob, position)?;
    // Built at rest under gravity: a velocity `v` is `v - g h / 2` half a step back.
    let v = swing_velocity(&world, bob)?;
    fresh.set_velocity(fresh_bob, v - GRAVITY * (0.5 * to))?;
    world.set_dt(to)?;
    let mut gap = 0.0f64;
    while fresh.time() < 0.5 - 1.0e-9 {
        world.step();
        fresh.step();
        gap = gap.max((pendulum_energy(&world, bob)? - pendulum_energy(&fresh, fresh_bob)?).abs());
    }
    Ok(gap)
}

/// After a change the pendulum goes on as one started afresh at the new step
/// from the same position and velocity would. Measured (J, of `m g L` = 9.81):
///
/// | change | trajectory | seed |
/// |---|---|---|
/// | 60 -> 6 Hz | 0.10 | 0.68 |
/// | 6 -> 60 Hz | 0.060 | 0.043 |
/// | 60 -> 600 Hz | 0.0020 | 0.029 |
/// | 600 -> 60 Hz | 0.0024 | 0.055 |
///
/// The rod's pull is not in the acceleration the correction uses, so the
/// history is resampled with an error of `a_rod (h' - h) / 2` along the rod;
/// the next projection turns a part of order `a_rod h v h' / (2 L)` of it into
/// swing, which is what is left at 6 Hz. (At 6 -> 60 Hz the switch is near the
/// bottom, where the seed's own error, tangential gravity times
/// `(h' - h) / 2`, is small.)
#[test]
fn a_pendulum_keeps_its_energy_across_changes() -> TestResult {
    let cases = [
        (60.0, 6.0, 0.15, 3.0),
        (6.0, 60.0, 0.1, 0.0),
        (60.0, 600.0, 0.005, 5.0),
        (600.0, 60.0, 0.005, 5.0),
    ];
    for (from, to, bound, seed_over) in cases {
        let (from, to) = (1.0 / from, 1.0 / to);
        let gap = energy_after_a_change(from, to, DtCorrection::Trajectory)?;
        let seed = energy_after_a_change(from, to, DtCorrection::Seed)?;
        println!(
            "pendulum {:.0} -> {:.0} Hz: energy {gap:.1e} J off a pendulum started at \
             {:.0} Hz, with the seed's formula {seed:.1e} J",
            1.0 / from,
            1.0 / to,
            1.0 / to
        );
        assert!(gap < bound, "{gap} J");
        assert!(seed > seed_over * gap, "seed {seed} J, trajectory {gap} J");
    }
    Ok(())
}

#[test]
fn a_resting_box_stays_at_rest_across_changes() -> TestResult {
    for correction in [DtCorrection::Trajectory, DtCorrection::Seed] {
        let settings = WorldSettings {
            dt_correction: correction,
            ..WorldSettings::default()
        };
        let mut world = builders::grounded_world_with(settings, 1.0 / 60.0)?;
        let half = DVec3::splat(0.25);
        world.add_box(
            DVec3::new(0.0, 0.25, 0.0),
            half,
            DQuat::IDENTITY,
            10.0,
            Material::default(),
        )?;
        for _ in 0..60 {
            world.step();
        }
        let rest = world.particles().positions().to_vec();
        let (mut drift, mut speed) = (0.0f64, 0.0f64);
        for dt in [1.0 / 6.0, 1.0 / 60.0, 1.0 / 600.0, 1.0 / 60.0] {
            world.set_dt(dt)?;
            for _ in 0..20 {
                world.step();
                let moved = world.particles().positions().iter().zip(&rest);
                drift = moved.map(|(p, r)| (*p - *r).length()).fold(drift, f64::max);
                speed = world
                    .velocities()
                    .iter()
                    .map(|v| v.length())
                    .fold(speed, f64::max);
            }
        }
        println!("{correction:?}: a resting box moved {drift:.1e} m, at most {speed:.1e} m/s");
        assert!(drift < 1.0e-3, "{correction:?}: {drift} m");
        assert!(speed < 0.05, "{correction:?}: {speed} m/s");
    }
    Ok(())
}

/// A 1 m pendulum swinging from 0.5 rad; returns the bob after 3 s.
fn swing(changes: &[f64]) -> Result<DVec3> {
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
fn changing_substeps_keeps_velocity_now() -> TestResult {
    let mut world = earth_world(1.0 / 60.0);
    movers(&mut world)?;
    world.step();
    for substeps in [4, 1, 7, 2] {
        let before = world.velocities_now();
        world.set_solver(SolverSettings {
            substeps,
            ..SolverSettings::default()
        })?;
        assert_eq!(world.substep_dt(), world.dt() / f64::from(substeps));
        for (v, b) in world.velocities_now().iter().zip(&before) {
            let error = relative(*v, *b);
            assert!(error < 1.0e-12, "substeps {substeps}: error {error}");
        }
        world.step();
    }
    Ok(())
}
