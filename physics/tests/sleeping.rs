//! Islands and sleeping: what rests falls asleep and costs nothing; every
//! cause wakes it, at rest, where it slept; nothing that should move stays
//! asleep; a sleeping island does not change the bits of an awake one.

mod common;

use common::{G, TestResult, bits, earth_world};
use quiver_physics::{
    DVec3, Material, ParticleDesc, ParticleId, Shape, SleepSettings, World, builders,
};

const DT: f64 = 1.0 / 60.0;
const RADIUS: f64 = 0.1;

/// A world with a ground (a static half-space at y = 0).
fn ground_world() -> World {
    let mut world = earth_world(DT);
    world
        .add_collider(
            Shape::HalfSpace {
                point: DVec3::ZERO,
                normal: DVec3::Y,
            },
            Material::default(),
        )
        .expect("ground");
    world
}

/// A 1 kg ball of radius [`RADIUS`] at `position`.
fn ball(world: &mut World, position: DVec3) -> ParticleId {
    world
        .add_particle(ParticleDesc::new(position, 1.0).with_radius(RADIUS))
        .expect("ball")
}

/// Steps until `id` sleeps; returns the steps taken (at most `limit`).
fn until_asleep(world: &mut World, id: ParticleId, limit: usize) -> usize {
    for step in 1..=limit {
        world.step();
        if world.is_asleep(id).expect("known") {
            return step;
        }
    }
    panic!("still awake after {limit} steps");
}

/// A ball resting on the ground, asleep.
fn sleeping_ball() -> (World, ParticleId) {
    let mut world = ground_world();
    let id = ball(&mut world, DVec3::new(0.0, RADIUS, 0.0));
    until_asleep(&mut world, id, 120);
    (world, id)
}

#[test]
fn a_ball_at_rest_sleeps_after_the_time_and_then_costs_nothing() {
    let mut world = ground_world();
    let id = ball(&mut world, DVec3::new(0.0, RADIUS, 0.0));
    let steps = until_asleep(&mut world, id, 120);
    // Half a second at rest: 30 steps, after the one that put it on the ground.
    assert!((30..=32).contains(&steps), "slept after {steps} steps");
    assert_eq!(world.velocity(id).expect("known"), DVec3::ZERO);
    let slept = world.position(id).expect("known");
    for _ in 0..100 {
        let report = world.step();
        assert_eq!((report.iterations, report.asleep, report.awake), (0, 1, 0));
    }
    assert_eq!(world.position(id).expect("known"), slept);
}

#[test]
fn with_sleeping_off_nothing_sleeps() {
    let mut world = ground_world();
    let id = ball(&mut world, DVec3::new(0.0, RADIUS, 0.0));
    world
        .set_sleep_settings(SleepSettings {
            enabled: false,
            ..SleepSettings::default()
        })
        .expect("valid");
    for _ in 0..300 {
        assert_eq!(world.step().asleep, 0);
    }
    assert!(!world.is_asleep(id).expect("known"));
}

/// A world whose ground is frictionless ice, and the ice.
fn ice_world() -> Result<(World, Material), Box<dyn std::error::Error>> {
    let mut world = earth_world(DT);
    let ice = Material {
        static_friction: 0.0,
        kinetic_friction: 0.0,
        restitution: 0.0,
    };
    world.add_collider(
        Shape::HalfSpace {
            point: DVec3::ZERO,
            normal: DVec3::Y,
        },
        ice,
    )?;
    Ok((world, ice))
}

#[test]
fn a_slow_creep_stays_awake_until_the_drift_allowed_covers_it() -> TestResult {
    // 3 cm/s across frictionless ice: below the speed threshold (5 cm/s),
    // above the drift allowed (1 cm/s), so it does not sleep.
    let (mut world, ice) = ice_world()?;
    let id = ball(&mut world, DVec3::new(0.0, RADIUS, 0.0));
    world.set_material(id, ice)?;
    world.set_velocity(id, DVec3::new(0.03, 0.0, 0.0))?;
    for _ in 0..300 {
        world.step();
    }
    assert!(!world.is_asleep(id)?);
    assert!(world.velocity(id)?.x > 0.029, "{}", world.velocity(id)?);
    // Allow 5 cm/s of drift and it sleeps, still moving: the thresholds are
    // what says "at rest".
    world.set_sleep_settings(SleepSettings {
        displacement: 0.05,
        ..SleepSettings::default()
    })?;
    until_asleep(&mut world, id, 60);
    Ok(())
}

/// Wakes the sleeping ball with `cause`, checks it is awake and `then` holds
/// of its motion, and that it falls asleep again once at rest.
fn wakes(
    cause: impl FnOnce(&mut World, ParticleId) -> TestResult,
    then: impl FnOnce(&mut World, ParticleId) -> TestResult,
) -> TestResult {
    let (mut world, id) = sleeping_ball();
    cause(&mut world, id)?;
    assert!(!world.is_asleep(id)?, "still asleep");
    then(&mut world, id)?;
    until_asleep(&mut world, id, 600);
    Ok(())
}

#[test]
fn an_impulse_a_force_or_a_velocity_wakes_it_and_moves_it() -> TestResult {
    let up = DVec3::new(0.0, 2.0, 0.0);
    wakes(
        |w, id| Ok(w.apply_impulse(id, up)?),
        |w, id| {
            w.step();
            assert!(w.velocity(id)?.y > 1.5, "{}", w.velocity(id)?);
            Ok(())
        },
    )?;
    wakes(
        |w, id| Ok(w.apply_force(id, DVec3::new(0.0, 3.0 * G, 0.0))?),
        |w, id| {
            let before = w.position(id)?;
            w.step();
            assert!(w.position(id)?.y > before.y, "a force lifts it");
            Ok(())
        },
    )?;
    wakes(
        |w, id| Ok(w.set_velocity(id, up)?),
        |w, id| {
            w.step();
            assert!(w.position(id)?.y > RADIUS + 0.02);
            Ok(())
        },
    )
}

#[test]
fn a_teleport_a_new_mass_or_a_new_constraint_wakes_it() -> TestResult {
    wakes(
        |w, id| Ok(w.teleport(id, DVec3::new(1.0, 1.0, 0.0))?),
        |w, id| {
            w.step();
            assert!(w.position(id)?.y < 1.0, "it falls from where it was put");
            Ok(())
        },
    )?;
    wakes(|w, id| Ok(w.set_mass(id, 2.0)?), |_, _| Ok(()))?;
    wakes(|w, id| Ok(w.set_radius(id, 0.2)?), |_, _| Ok(()))?;
    wakes(
        |w, id| {
            let anchor = w.add_particle(ParticleDesc::new(DVec3::new(0.0, 1.0, 0.0), 0.0))?;
            w.add_max_distance(anchor, id, Some(0.5))?;
            Ok(())
        },
        |w, id| {
            for _ in 0..30 {
                w.step();
            }
            let y = w.position(id)?.y;
            assert!(y > 0.45, "the rope lifts it off the ground: y = {y}");
            Ok(())
        },
    )
}

#[test]
fn a_tick_rate_or_gravity_change_wakes_it_at_rest() -> TestResult {
    wakes(
        |w, _| Ok(w.set_dt(1.0 / 30.0)?),
        |w, id| {
            assert_eq!(w.velocity(id)?, DVec3::ZERO, "wakes at rest");
            Ok(())
        },
    )?;
    wakes(
        |w, _| Ok(w.set_gravity(DVec3::new(0.0, 9.81, 0.0))?),
        |w, id| {
            for _ in 0..10 {
                w.step();
            }
            assert!(w.position(id)?.y > RADIUS + 0.1, "it falls up");
            w.set_gravity(DVec3::new(0.0, -9.81, 0.0))?;
            Ok(())
        },
    )
}

#[test]
fn a_ball_dropped_on_a_sleeper_wakes_it_and_both_come_to_rest() -> TestResult {
    let (mut world, below) = sleeping_ball();
    let slept = world.position(below)?;
    let above = ball(&mut world, DVec3::new(0.0, 1.0, 0.0));
    let mut woke = None;
    for step in 1..=60 {
        let report = world.step();
        if !world.is_asleep(below)? {
            woke = Some(step);
            break;
        }
        assert_eq!(report.asleep, 1);
        assert_eq!(world.position(below)?, slept, "a sleeper does not move");
    }
    // It falls 0.7 m (0.38 s, 23 steps) before the contact reach.
    let woke = woke.ok_or("the sleeper never woke")?;
    assert!((20..=25).contains(&woke), "woke at step {woke}");
    // Under a new load it is pushed, not left in the other ball: they end at
    // rest apart, one island, asleep together.
    until_asleep(&mut world, above, 600);
    assert!(world.is_asleep(below)?);
    let gap = world.position(above)?.distance(world.position(below)?);
    assert!(
        gap > 2.0 * RADIUS * 0.99,
        "overlap {} m",
        2.0 * RADIUS - gap
    );
    Ok(())
}

#[test]
fn a_rope_whose_pin_moved_wakes() -> TestResult {
    let mut world = earth_world(DT);
    let top = DVec3::new(0.0, 2.0, 0.0);
    let rope = builders::rope(&mut world, top, DVec3::NEG_Y, 10, 0.1, 0.1, false)?;
    let pin = world.add_pin(rope[0], None)?;
    let end = *rope.last().ok_or("empty rope")?;
    until_asleep(&mut world, end, 600);
    assert!(rope.iter().all(|&p| world.is_asleep(p).unwrap_or(false)));
    world.set_pin_target(pin, top + DVec3::new(0.5, 0.0, 0.0))?;
    assert!(!world.is_asleep(end)?);
    for _ in 0..30 {
        world.step();
    }
    assert!(
        world.position(end)?.x > 0.1,
        "the rope swings after its pin"
    );
    Ok(())
}

#[test]
fn an_immovable_particle_put_against_a_sleeper_wakes_it() -> TestResult {
    let (mut world, id) = sleeping_ball();
    let post = world
        .add_particle(ParticleDesc::new(DVec3::new(3.0, RADIUS, 0.0), 0.0).with_radius(RADIUS))?;
    world.step();
    assert!(world.is_asleep(id)?, "far away, it wakes nothing");
    world.teleport(post, DVec3::new(1.5 * RADIUS, RADIUS, 0.0))?;
    assert!(!world.is_asleep(id)?);
    for _ in 0..10 {
        world.step();
    }
    let gap = world.position(id)?.distance(world.position(post)?);
    assert!(
        gap > 2.0 * RADIUS * 0.99,
        "pushed out of the post: gap {gap}"
    );
    Ok(())
}

/// The sleeping ball woken beside a touching one that may not sleep, and
/// both stepped 2 s: the ball (first) and its neighbour.
fn beside_one_that_may_not_sleep()
-> Result<(World, ParticleId, ParticleId), Box<dyn std::error::Error>> {
    let (mut world, id) = sleeping_ball();
    let other = ball(&mut world, DVec3::new(2.0 * RADIUS, RADIUS, 0.0));
    world.set_can_sleep(other, false)?;
    world.wake(id)?;
    for _ in 0..120 {
        world.step();
    }
    Ok((world, id, other))
}

#[test]
fn a_particle_that_may_not_sleep_keeps_its_island_awake() -> TestResult {
    let (mut world, id, other) = beside_one_that_may_not_sleep()?;
    // Touching, so one island: neither sleeps.
    assert!(!world.is_asleep(id)? && !world.is_asleep(other)?);
    world.set_can_sleep(other, true)?;
    until_asleep(&mut world, other, 120);
    assert!(world.is_asleep(id)?);
    Ok(())
}

/// A ball that has rested long enough, kept awake by a touching one that may
/// not sleep, sleeps within a few steps of that one rolling away: its island
/// came to rest with no particle newly rested (islands are looked for again
/// every 8 steps meanwhile, `ISLAND_PERIOD`).
#[test]
fn a_ball_left_alone_by_a_moving_neighbour_sleeps_soon_after() -> TestResult {
    let (mut world, id, other) = beside_one_that_may_not_sleep()?;
    assert!(
        !world.is_asleep(id)?,
        "one island with a particle that may not sleep"
    );
    world.set_velocity(other, DVec3::new(3.0, 0.0, 0.0))?;
    let steps = until_asleep(&mut world, id, 60);
    println!("asleep {steps} steps after its neighbour left");
    assert!(steps <= 12, "{steps} steps");
    assert!(!world.is_asleep(other)?);
    Ok(())
}

/// Four balls in a row on the ground and a pendulum swinging beside them,
/// far enough not to touch: two islands.
fn row_and_pendulum(sleep: bool) -> (World, Vec<ParticleId>, ParticleId) {
    let mut world = ground_world();
    let row: Vec<ParticleId> = (0..4)
        .map(|k| ball(&mut world, DVec3::new(2.0 * RADIUS * k as f64, RADIUS, 0.0)))
        .collect();
    let pivot = world
        .add_particle(ParticleDesc::new(DVec3::new(0.0, 2.0, 3.0), 0.0))
        .expect("pivot");
    let bob = world
        .add_particle(ParticleDesc::new(DVec3::new(0.8, 1.4, 3.0), 1.0).with_radius(RADIUS))
        .expect("bob");
    world.add_distance(pivot, bob, None).expect("rod");
    if !sleep {
        world
            .set_sleep_settings(SleepSettings {
                enabled: false,
                ..SleepSettings::default()
            })
            .expect("valid");
    }
    (world, row, bob)
}

#[test]
fn a_sleeping_island_leaves_an_awake_one_bit_for_bit_as_it_would_be() {
    let (mut sleeping, row, bob) = row_and_pendulum(true);
    let (mut awake, _, _) = row_and_pendulum(false);
    let mut asleep_from = None;
    for step in 0..600 {
        let report = sleeping.step();
        awake.step();
        if report.asleep == 4 && asleep_from.is_none() {
            asleep_from = Some(step);
        }
        let (s, a) = (
            sleeping.particles().positions(),
            awake.particles().positions(),
        );
        assert_eq!(
            bits(&s[bob.index()..=bob.index()]),
            bits(&a[bob.index()..=bob.index()]),
            "the pendulum differs at step {step}"
        );
    }
    assert!(asleep_from.is_some(), "the row never slept");
    assert!(row.iter().all(|&p| sleeping.is_asleep(p).unwrap_or(false)));
    assert!(
        !sleeping.is_asleep(bob).expect("known"),
        "a swinging bob sleeps"
    );
}

#[test]
fn a_woken_island_resumes_from_exactly_where_it_slept() -> TestResult {
    // A small heap of spheres in a box, asleep.
    let build = || -> Result<World, Box<dyn std::error::Error>> {
        let mut world = earth_world(DT);
        builders::open_box(&mut world, 0.3, 1.0, Material::default())?;
        builders::pile(&mut world, 60, 0.05, 0.1, 0.3, 3)?;
        Ok(world)
    };
    let mut world = build()?;
    let first = ParticleId(0);
    until_asleep(&mut world, first, 600);
    assert_eq!(world.asleep_count(), 60, "one island");
    let slept = world.particles().positions().to_vec();
    assert_eq!(bits(world.particles().previous_positions()), bits(&slept));
    for _ in 0..50 {
        world.step();
    }
    world.wake(first)?;
    assert_eq!(world.asleep_count(), 0);
    assert_eq!(bits(world.particles().positions()), bits(&slept));
    // The expectation: the same scene put at rest where it slept.
    let mut expected = build()?;
    expected.restore_motion(&slept, &slept, world.time(), world.step_count())?;
    expected.set_sleep_settings(SleepSettings {
        enabled: false,
        ..SleepSettings::default()
    })?;
    for step in 0..20 {
        world.step();
        expected.step();
        assert_eq!(
            bits(world.particles().positions()),
            bits(expected.particles().positions()),
            "step {step} after waking"
        );
    }
    Ok(())
}

#[test]
fn boxes_near_enough_to_wake_each_other_sleep_together_and_stay_asleep() -> TestResult {
    // Two boxes 10 cm apart on the ground: not touching, but each within the
    // other's wake reach (bounding spheres of 0.43 m). Asleep apart, each
    // would wake the other at once.
    let mut world = ground_world();
    let half = DVec3::splat(0.25);
    let a = world.add_box(
        DVec3::new(0.0, 0.25, 0.0),
        half,
        quiver_physics::DQuat::IDENTITY,
        1.0,
        Material::default(),
    )?;
    world.add_box(
        DVec3::new(0.6, 0.25, 0.0),
        half,
        quiver_physics::DQuat::IDENTITY,
        1.0,
        Material::default(),
    )?;
    let corner = ParticleId(world.bodies().get(a).ok_or("box")?.particles[0]);
    until_asleep(&mut world, corner, 120);
    assert_eq!(world.asleep_count(), 16, "one island of both boxes");
    for _ in 0..120 {
        assert_eq!(world.step().asleep, 16, "woke without a cause");
    }
    Ok(())
}

#[test]
fn a_creep_below_the_drift_allowed_sleeps_however_long_it_lasts() -> TestResult {
    // Two balls side by side on frictionless ice, touching (one island),
    // sliding at 0.9 cm/s: below the drift allowed (1 cm/s). The second
    // starts its rest a quarter second after the first, so their rests are
    // out of step: if the drift were measured from where each rest began,
    // each would use up its 5 mm every 0.56 s, never both past the half
    // second at once, and the island would never sleep.
    let (mut world, ice) = ice_world()?;
    let creep = DVec3::new(0.009, 0.0, 0.0);
    let a = ball(&mut world, DVec3::new(0.0, RADIUS, 0.0));
    let b = ball(&mut world, DVec3::new(0.0, RADIUS, 2.0 * RADIUS));
    for id in [a, b] {
        world.set_material(id, ice)?;
        world.set_velocity(id, creep)?;
    }
    for _ in 0..15 {
        world.step();
    }
    // One step at 10 cm/s restarts the second ball's rest.
    world.set_velocity(b, DVec3::new(0.1, 0.0, 0.0))?;
    world.step();
    world.set_velocity(b, creep)?;
    let steps = until_asleep(&mut world, a, 300);
    assert!(world.is_asleep(b)?, "one island");
    // The second ball rests from then on, and the island sleeps a half
    // second (30 steps) later.
    assert!(
        (29..=32).contains(&steps),
        "asleep {steps} steps after the kick"
    );
    Ok(())
}

/// A 40-box pile (`builders::box_pile`, 0.2 m cubes poured into an open box
/// 1.2 m wide) on the box pile's settings, and its cubes.
fn box_pile() -> Result<(World, Vec<quiver_physics::bodies::BodyId>), Box<dyn std::error::Error>> {
    let solver = quiver_physics::SolverSettings {
        iterations: 4,
        substeps: 4,
        ..quiver_physics::SolverSettings::default()
    };
    let settings = quiver_physics::WorldSettings {
        solver,
        ..quiver_physics::WorldSettings::default()
    };
    let mut world = World::new(settings, DT)?;
    let material = Material {
        static_friction: 0.5,
        kinetic_friction: 0.4,
        restitution: 0.0,
    };
    let desc = builders::BoxPileDesc {
        count: 40,
        size: 0.2,
        mass: 0.5,
        half_width: 0.6,
        wall_height: 2.0,
        seed: 7,
        material,
    };
    let cubes = builders::box_pile(&mut world, &desc, None)?;
    Ok((world, cubes))
}

/// Steps until every movable particle sleeps; returns the steps taken.
fn until_all_asleep(world: &mut World, limit: usize) -> usize {
    for step in 1..=limit {
        let report = world.step();
        if report.awake == 0 && report.asleep > 0 {
            return step;
        }
    }
    panic!(
        "{} particles still awake after {limit} steps",
        world.particles().len() - world.asleep_count()
    );
}

#[test]
fn a_box_dropped_on_the_sleeping_pile_wakes_what_it_hits_and_the_pile_settles_again() -> TestResult
{
    let (mut world, cubes) = box_pile()?;
    let poured = until_all_asleep(&mut world, 1200);
    let pile = world.asleep_count();
    assert_eq!(pile, 8 * cubes.len());
    let slept = world.particles().positions().to_vec();
    let top = slept.iter().map(|p| p.y).fold(f64::MIN, f64::max);
    // A cube dropped from 1 m above the top of the pile.
    let dropped = world.add_box(
        DVec3::new(0.05, top + 1.0, -0.05),
        DVec3::splat(0.1),
        quiver_physics::DQuat::from_rotation_y(0.3),
        0.5,
        Material {
            static_friction: 0.5,
            kinetic_friction: 0.4,
            restitution: 0.0,
        },
    )?;
    let corner = world.bodies().get(dropped).ok_or("cube")?.particles[0] as usize;
    let mut woke = None;
    for step in 1..=120 {
        let report = world.step();
        if report.asleep < pile as u32 {
            woke = Some(step);
            break;
        }
        assert_eq!(
            &world.particles().positions()[..pile],
            &slept[..],
            "the pile does not move while it sleeps"
        );
    }
    // Free fall through 1 m, less the reach of the wake test, takes about
    // 0.4 s (27 steps): it wakes then, not before.
    let woke = woke.ok_or("the pile never woke")?;
    assert!((18..=30).contains(&woke), "woke at step {woke}");
    assert!(
        world.particles().positions()[corner].y > top - 0.2,
        "woken before it passed through"
    );
    let settled = until_all_asleep(&mut world, 1200);
    let moved = (world.particles().positions()[..pile].iter().zip(&slept))
        .map(|(p, q)| p.distance(*q))
        .fold(0.0, f64::max);
    assert!(moved > 1.0e-4, "the pile took the new load: {moved} m");
    let rest = world.particles().positions()[corner].y;
    assert!(
        rest > 0.1 && rest < top + 0.5,
        "the dropped cube rests on the pile at {rest} m"
    );
    println!(
        "pile asleep at step {poured}; woke {woke} steps after the drop; asleep again {settled} steps later; the pile moved at most {moved:.4} m"
    );
    Ok(())
}
