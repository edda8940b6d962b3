//! A ragdoll dropped from 5 m never bends a joint past its limit.

use quiver_physics::builders::{self, RagdollDesc};
use quiver_physics::{DVec3, World};

fn angle_at(world: &World, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let _ = world;
    (a - b).angle_between(c - b)
}

#[test]
fn ragdoll_dropped_from_five_metres_keeps_its_joint_limits() {
    let scene = quiver_scene::library::load_scene("ragdoll-drop").expect("loads");
    let mut world = scene.build().expect("builds");
    // The scene's ragdoll; rebuild the same one by hand to learn its joints.
    let mut reference = World::new(*scene.settings(), scene.dt()).expect("world");
    let desc = RagdollDesc {
        rotation: glam::DQuat::from_euler(
            glam::EulerRot::ZYX,
            20f64.to_radians(),
            0.0,
            70f64.to_radians(),
        ),
        ..RagdollDesc::new(DVec3::new(0.0, 5.0, 0.0), 70.0)
    };
    let ragdoll = builders::ragdoll(&mut reference, &desc, None).expect("ragdoll");
    assert_eq!(
        reference.particles().positions(),
        world.particles().positions(),
        "the scene's ragdoll is the builder's"
    );
    let mut worst_excess = 0.0f64;
    let mut lowest = f64::INFINITY;
    for _ in 0..300 {
        world.step();
        let p = world.particles().positions();
        for j in &ragdoll.joints {
            let angle = angle_at(&world, p[j.a.index()], p[j.b.index()], p[j.c.index()]);
            worst_excess = worst_excess.max(j.min - angle).max(angle - j.max);
        }
        lowest = lowest.min(p.iter().map(|q| q.y).fold(f64::INFINITY, f64::min));
    }
    let hips = world.particles().positions()[ragdoll.built.particles[0].index()];
    println!(
        "ragdoll: worst joint excess {:.3} degrees, lowest particle {lowest:.3} m, hips end at {hips}",
        worst_excess.to_degrees()
    );
    assert!(
        worst_excess < 1f64.to_radians(),
        "a joint went {} degrees past its limit",
        worst_excess.to_degrees()
    );
    assert!(hips.y < 0.5, "the ragdoll did not land: hips at {hips}");
    assert!(lowest > 0.0, "a particle went below the ground: {lowest}");
}

#[test]
fn ragdoll_is_one_collision_group_and_collides_with_the_ground() {
    let mut world = builders::grounded_world(4, 10, 1.0 / 60.0).expect("world");
    let ragdoll = builders::ragdoll(
        &mut world,
        &RagdollDesc::new(DVec3::new(0.0, 1.0, 0.0), 70.0),
        Some("ragdoll".into()),
    )
    .expect("ragdoll");
    let body = world.bodies().get(ragdoll.built.body).expect("body");
    assert_eq!(body.particles.len(), 15);
    assert_eq!(body.name.as_deref(), Some("ragdoll"));
    assert!(ragdoll.joints.len() >= 4);
    for _ in 0..180 {
        world.step();
    }
    let radii = world.particles().radii();
    for &p in &ragdoll.built.particles {
        let y = world.position(p).expect("particle").y;
        assert!(radii[p.index()] > 0.0);
        assert!(
            y >= radii[p.index()] * 0.9,
            "particle {} at {y} is in the ground",
            p.0
        );
    }
}
