//! Every built-in scene loads, builds and steps; the default scene carries
//! the avatar template the server uses.

use quiver_scene::{AvatarShape, library};

#[test]
fn every_library_scene_steps_sixty_times_without_nan() {
    for name in library::names() {
        let scene = library::load_scene(name).expect("built-in scene loads");
        let mut world = scene.build().expect("built-in scene builds");
        let started = std::time::Instant::now();
        for step in 0..60 {
            let report = world.step();
            assert!(
                report.max_violation.is_finite(),
                "{name}: step {step} reported violation {}",
                report.max_violation
            );
        }
        let positions = world.particles().positions();
        assert!(
            positions.iter().all(|p| p.is_finite()),
            "{name} produced a non-finite position"
        );
        assert!(
            world.velocities().iter().all(|v| v.is_finite()),
            "{name} produced a non-finite velocity"
        );
        println!(
            "{name}: {} particles, {} bodies, 60 steps in {:?}, violation {:.2e}",
            world.particle_count(),
            world.bodies().len(),
            started.elapsed(),
            world.max_violation()
        );
    }
}

#[test]
fn the_default_scene_is_the_playground_with_an_avatar() {
    assert_eq!(library::DEFAULT, "playground");
    let scene = library::load_scene(library::DEFAULT).expect("loads");
    let avatar = scene
        .avatar()
        .expect("the playground has an avatar template");
    assert!(matches!(avatar.shape, AvatarShape::Capsule { .. }));
    assert!(
        avatar.spawn.len() >= 16,
        "{} spawn points",
        avatar.spawn.len()
    );
    assert!(avatar.max_players >= 64);
    // Spawn points are spread out: no two closer than a body width.
    for (i, a) in avatar.spawn.iter().enumerate() {
        for b in &avatar.spawn[i + 1..] {
            assert!(
                a.distance(*b) > 2.0,
                "spawn points {a} and {b} are too close"
            );
        }
    }
    let world = scene.build().expect("builds");
    assert!(world.bodies().len() >= 8);
}

#[test]
fn bodies_keep_their_scene_names() {
    let scene = library::load_scene("box-stack").expect("loads");
    let world = scene.build().expect("builds");
    let names: Vec<&str> = world
        .bodies()
        .iter()
        .filter_map(|(_, b)| b.name.as_deref())
        .collect();
    assert_eq!(names.len(), 10);
    assert_eq!(names[0], "box-0");
    assert_eq!(names[9], "box-9");
}
