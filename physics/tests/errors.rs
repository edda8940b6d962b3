//! The API boundary refuses bad input with a `PhysicsError`, and a refused
//! call leaves the world as it was.

mod common;

use common::{TestResult, still_world};
use quiver_physics::constraints::PinId;
use quiver_physics::{DVec3, ParticleDesc, ParticleId, PhysicsError, World, WorldSettings};

fn particle_at(p: DVec3) -> ParticleDesc {
    ParticleDesc::new(p, 1.0)
}

#[test]
fn non_finite_particle_values_are_refused() {
    let mut world = still_world(1.0 / 60.0);
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let cases = [
            ("particle position", particle_at(DVec3::new(0.0, bad, 0.0))),
            (
                "particle velocity",
                particle_at(DVec3::ZERO).with_velocity(DVec3::splat(bad)),
            ),
            ("particle mass", ParticleDesc::new(DVec3::ZERO, bad)),
        ];
        for (what, desc) in cases {
            match world.add_particle(desc) {
                Err(PhysicsError::NotFinite { what: w, .. }) => assert_eq!(w, what),
                other => panic!("{what} = {bad}: {other:?}"),
            }
        }
    }
    assert_eq!(world.particle_count(), 0, "nothing was added");
}

#[test]
fn negative_mass_and_radius_are_refused() {
    let mut world = still_world(1.0 / 60.0);
    let err = world
        .add_particle(ParticleDesc::new(DVec3::ZERO, -1.0))
        .expect_err("negative mass");
    assert!(
        matches!(err, PhysicsError::OutOfRange { what: "particle mass", value, .. } if value == -1.0),
        "{err:?}"
    );
    assert!(err.to_string().contains("particle mass"), "{err}");
    let err = world
        .add_particle(particle_at(DVec3::ZERO).with_radius(-0.1))
        .expect_err("negative radius");
    assert!(
        matches!(
            err,
            PhysicsError::OutOfRange {
                what: "particle radius",
                ..
            }
        ),
        "{err:?}"
    );
}

#[test]
fn zero_negative_and_non_finite_steps_are_refused() {
    for dt in [0.0, -1.0 / 60.0, 1.0e-9, 5.0] {
        match World::new(WorldSettings::default(), dt) {
            Err(PhysicsError::OutOfRange {
                what: "dt", value, ..
            }) => assert_eq!(value, dt),
            other => panic!("dt {dt}: {other:?}"),
        }
    }
    for dt in [f64::NAN, f64::INFINITY] {
        assert!(matches!(
            World::new(WorldSettings::default(), dt),
            Err(PhysicsError::NotFinite { what: "dt", .. })
        ));
    }
    let mut world = still_world(1.0 / 60.0);
    for dt in [0.0, -0.5, f64::NAN] {
        assert!(world.set_dt(dt).is_err(), "set_dt({dt})");
        assert_eq!(world.dt(), 1.0 / 60.0, "dt unchanged after refusing {dt}");
    }
}

#[test]
fn unknown_particle_handles_are_refused() -> TestResult {
    let mut world = still_world(1.0 / 60.0);
    let a = world.add_particle(particle_at(DVec3::ZERO))?;
    let ghost = ParticleId(7);
    let expected = PhysicsError::UnknownParticle { index: 7, count: 1 };
    assert_eq!(world.add_distance(a, ghost, None), Err(expected.clone()));
    assert_eq!(
        world.add_min_distance(ghost, a, Some(1.0)),
        Err(expected.clone())
    );
    assert_eq!(world.add_pin(ghost, None), Err(expected.clone()));
    assert_eq!(world.position(ghost), Err(expected.clone()));
    assert_eq!(world.velocity(ghost), Err(expected.clone()));
    assert_eq!(world.apply_impulse(ghost, DVec3::X), Err(expected.clone()));
    assert_eq!(world.apply_force(ghost, DVec3::X), Err(expected.clone()));
    assert_eq!(world.teleport(ghost, DVec3::X), Err(expected.clone()));
    assert!(
        world
            .add_plane(DVec3::ZERO, DVec3::Y, Some(&[ghost]))
            .is_err()
    );
    assert!(expected.to_string().contains("unknown particle 7"));
    assert!(world.constraints().is_empty(), "nothing was added");
    let err = world
        .set_pin_target(PinId(3), DVec3::ZERO)
        .expect_err("no pins yet");
    assert!(matches!(
        err,
        PhysicsError::UnknownHandle {
            what: "pin",
            index: 3,
            count: 0
        }
    ));
    Ok(())
}

#[test]
fn a_constraint_from_a_particle_to_itself_is_refused() -> TestResult {
    let mut world = still_world(1.0 / 60.0);
    let a = world.add_particle(particle_at(DVec3::ZERO))?;
    let b = world.add_particle(particle_at(DVec3::X))?;
    let c = world.add_particle(particle_at(DVec3::Y))?;
    let refusals = [
        ("distance", world.add_distance(a, a, Some(1.0)).map(|_| ())),
        (
            "min_distance",
            world.add_min_distance(b, b, None).map(|_| ()),
        ),
        (
            "max_distance",
            world.add_max_distance(c, c, None).map(|_| ()),
        ),
        ("angle", world.add_angle(a, b, a, 0.1, 1.0).map(|_| ())),
        ("collinear", world.add_collinear(&[a, b, b]).map(|_| ())),
    ];
    for (kind, result) in refusals {
        match result {
            Err(PhysicsError::InvalidConstraint { kind: k, reason }) => {
                assert_eq!(k, kind);
                assert!(reason.contains("appears twice"), "{reason}");
            }
            other => panic!("{kind}: {other:?}"),
        }
    }
    assert!(world.constraints().is_empty());
    Ok(())
}

#[test]
fn a_zero_or_non_finite_plane_normal_is_refused() {
    let mut world = still_world(1.0 / 60.0);
    match world.add_plane(DVec3::ZERO, DVec3::ZERO, None) {
        Err(PhysicsError::InvalidConstraint {
            kind: "plane",
            reason,
        }) => {
            assert!(reason.contains("zero length"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        world.add_plane(DVec3::ZERO, DVec3::new(0.0, f64::NAN, 0.0), None),
        Err(PhysicsError::NotFinite {
            what: "plane normal",
            ..
        })
    ));
    assert!(matches!(
        world.add_plane(DVec3::splat(f64::INFINITY), DVec3::Y, None),
        Err(PhysicsError::NotFinite {
            what: "plane point",
            ..
        })
    ));
    assert!(world.constraints().is_empty());
}

#[test]
fn other_non_finite_or_out_of_range_inputs_are_refused() -> TestResult {
    let mut world = still_world(1.0 / 60.0);
    let a = world.add_particle(particle_at(DVec3::ZERO))?;
    let b = world.add_particle(particle_at(DVec3::X))?;
    assert!(matches!(
        world.add_distance(a, b, Some(f64::NAN)),
        Err(PhysicsError::NotFinite { .. })
    ));
    assert!(matches!(
        world.add_distance(a, b, Some(-1.0)),
        Err(PhysicsError::InvalidConstraint {
            kind: "distance",
            ..
        })
    ));
    assert!(world.add_pin(a, Some(DVec3::splat(f64::NAN))).is_err());
    assert!(
        world
            .set_velocity(a, DVec3::new(f64::INFINITY, 0.0, 0.0))
            .is_err()
    );
    assert!(world.apply_force(a, DVec3::splat(f64::NAN)).is_err());
    assert!(world.set_gravity(DVec3::splat(f64::NAN)).is_err());
    assert!(world.set_damping(1.5).is_err());
    assert!(world.set_damping(-0.1).is_err());
    assert!(
        world.add_angle(a, b, ParticleId(0), 0.0, 1.0).is_err(),
        "a twice"
    );
    let before = world.particles().positions().to_vec();
    assert!(world.teleport(a, DVec3::splat(f64::NAN)).is_err());
    assert_eq!(world.particles().positions(), before.as_slice());
    assert!(world.constraints().is_empty());
    Ok(())
}

#[test]
fn a_radius_can_be_changed_and_zero_takes_a_particle_out_of_collisions() {
    use quiver_physics::{Material, Shape};
    let mut world = World::new(WorldSettings::default(), 1.0 / 60.0).expect("world");
    world
        .add_collider(
            Shape::HalfSpace {
                point: DVec3::ZERO,
                normal: DVec3::Y,
            },
            Material::default(),
        )
        .expect("ground");
    let ball = world
        .add_particle(ParticleDesc::new(DVec3::new(0.0, 0.5, 0.0), 1.0).with_radius(0.5))
        .expect("ball");
    assert!(world.set_radius(ball, -1.0).is_err());
    assert!(world.set_radius(ball, f64::NAN).is_err());
    for _ in 0..30 {
        world.step();
    }
    assert!(
        world.position(ball).expect("ball").y > 0.45,
        "it rests on the ground"
    );
    world.set_radius(ball, 0.0).expect("zero is allowed");
    for _ in 0..30 {
        world.step();
    }
    assert!(
        world.position(ball).expect("ball").y < 0.4,
        "without a radius it sinks in"
    );
}
