//! Collisions: broad phase, contacts, static colliders, tunnelling.

use quiver_physics::{DVec3, ParticleDesc, SolverSettings, World, WorldSettings, builders};
use quiver_physics::{Material, Shape};

fn world(iterations: u32) -> World {
    let settings = WorldSettings {
        solver: SolverSettings {
            iterations,
            ..SolverSettings::default()
        },
        ..WorldSettings::default()
    };
    World::new(settings, 1.0 / 60.0).expect("valid settings")
}

#[test]
fn fast_sphere_does_not_tunnel_through_a_thin_wall() {
    let mut w = world(4);
    w.set_gravity(DVec3::ZERO).expect("gravity");
    // A 0.1 m thick wall at x = 0 (faces at ±0.05) and a 0.1 m sphere (radius 0.05).
    w.add_collider(
        Shape::Box {
            center: DVec3::ZERO,
            rotation: glam::DQuat::IDENTITY,
            half_extents: DVec3::new(0.05, 5.0, 5.0),
        },
        Material::default(),
    )
    .expect("wall");
    let ball = w
        .add_particle(
            ParticleDesc::new(DVec3::new(-5.0, 0.0, 0.0), 1.0)
                .with_radius(0.05)
                .with_velocity(DVec3::new(200.0, 0.0, 0.0)),
        )
        .expect("ball");
    for _ in 0..120 {
        w.step();
        let x = w.position(ball).expect("ball").x;
        assert!(x < -0.05, "the ball went into or through the wall: x = {x}");
    }
    let x = w.position(ball).expect("ball").x;
    assert!(
        x > -0.6,
        "the ball ended {x} m from the wall's centre, more than 0.5 m from its face"
    );
}

#[test]
fn sphere_pile_settles_without_deep_penetration() {
    let mut w = world(4);
    w.set_damping(0.1).expect("damping");
    let half = 1.0;
    builders::open_box(&mut w, half, 3.0, Material::default()).expect("box");
    let radius = 0.05;
    let balls = builders::pile(&mut w, 500, radius, 0.1, half, 7).expect("pile");
    for _ in 0..240 {
        w.step();
    }
    let p = w.particles().positions();
    let mut worst = 0.0f64;
    for (k, &a) in balls.iter().enumerate() {
        for &b in &balls[k + 1..] {
            let d = p[a.index()].distance(p[b.index()]);
            worst = worst.max(2.0 * radius - d);
        }
        let q = p[a.index()];
        assert!(q.y > radius * 0.9, "ball below the floor: {q}");
        assert!(
            q.x.abs() < half && q.z.abs() < half,
            "ball left the box: {q}"
        );
    }
    assert!(
        worst < 0.05 * radius,
        "deepest overlap {worst} m, more than 5% of the radius"
    );
}

#[test]
fn collisions_are_deterministic() {
    let run = || {
        let mut w = world(4);
        builders::open_box(&mut w, 0.5, 2.0, Material::default()).expect("box");
        builders::pile(&mut w, 200, 0.05, 0.1, 0.5, 3).expect("pile");
        for _ in 0..60 {
            w.step();
        }
        w.particles().positions().to_vec()
    };
    assert_eq!(run(), run());
}
