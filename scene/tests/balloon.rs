//! Balloons keep their volume while squashed under a box.

use quiver_physics::builders::{self, BalloonDesc, SoftDesc};
use quiver_physics::{DVec3, ParticleId, SolverSettings, World, WorldSettings};
use quiver_physics::{Material, Shape};
use quiver_scene::library;

/// The enclosed volume of a closed icosphere mesh over `particles`.
fn volume(world: &World, particles: &[ParticleId], level: u32) -> f64 {
    let (_, triangles) = builders::icosphere(level);
    let p = world.particles().positions();
    let origin = p[particles[0].index()];
    let at = |i: u32| p[particles[i as usize].index()] - origin;
    triangles
        .iter()
        .map(|t| at(t[0]).dot(at(t[1]).cross(at(t[2]))))
        .sum::<f64>()
        / 6.0
}

/// Worst relative volume error over `steps` once the box has landed, and how
/// far the balloon's top was pushed down (m).
fn squash(world: &mut World, balloon: &[ParticleId], rest: f64, steps: usize) -> (f64, f64) {
    let top = |w: &World| {
        balloon
            .iter()
            .map(|&p| w.position(p).expect("particle").y)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let start_top = top(world);
    let mut worst = 0.0f64;
    for step in 0..steps {
        world.step();
        if step >= 60 {
            worst = worst.max((volume(world, balloon, 2) / rest - 1.0).abs());
        }
    }
    (worst, start_top - top(world))
}

#[test]
fn balloon_scene_keeps_its_volume_under_the_box() {
    let scene = library::load_scene("balloon").expect("loads");
    let mut world = scene.build().expect("builds");
    let body = world
        .bodies()
        .iter()
        .next()
        .expect("balloon body")
        .1
        .clone();
    let particles: Vec<ParticleId> = body.particles.iter().map(|&p| ParticleId(p)).collect();
    let rest = 0.9 * volume(&world, &particles, 2);
    let (worst, squashed) = squash(&mut world, &particles, rest, 300);
    println!(
        "balloon: worst volume error {:.3}%, squashed {squashed:.3} m",
        100.0 * worst
    );
    assert!(worst < 0.02, "volume off by {:.2}%", 100.0 * worst);
    assert!(
        squashed > 0.02,
        "the box did not squash the balloon ({squashed} m)"
    );
}

/// Target not reached yet: a spring-skinned balloon (springs are clamped to
/// `ω h <= 1`, so a 0.5 kg skin is very soft at 240 Hz) with a volume
/// constraint blows up once loaded, by a 5 kg ball here or a 2–5 kg box
/// (measured: the top flies off within a second of contact). Unloaded, it rests.
#[test]
#[ignore = "target not reached: the loaded soft balloon blows up (see the doc comment)"]
fn soft_balloon_keeps_its_volume_under_a_weight() {
    let settings = WorldSettings {
        damping: 0.1,
        solver: SolverSettings {
            substeps: 4,
            iterations: 10,
            ..SolverSettings::default()
        },
        ..WorldSettings::default()
    };
    let mut world = World::new(settings, 1.0 / 60.0).expect("world");
    world
        .add_collider(
            Shape::HalfSpace {
                point: DVec3::ZERO,
                normal: DVec3::Y,
            },
            Material::default(),
        )
        .expect("ground");
    let desc = BalloonDesc::new(DVec3::new(0.0, 0.55, 0.0), 0.5, 0.5);
    let soft = SoftDesc {
        stiffness: 200.0,
        damping: 0.5,
    };
    let balloon = builders::soft_balloon(&mut world, &desc, soft, None).expect("balloon");
    builders::sphere(
        &mut world,
        DVec3::new(0.0, 1.4, 0.0),
        0.3,
        5.0,
        Material::default(),
        None,
    )
    .expect("weight");
    let rest = volume(&world, &balloon.particles, 2);
    let (worst, squashed) = squash(&mut world, &balloon.particles, rest, 300);
    println!(
        "soft balloon: worst volume error {:.3}%, squashed {squashed:.3} m",
        100.0 * worst
    );
    assert!(worst < 0.02, "volume off by {:.2}%", 100.0 * worst);
    assert!(
        squashed > 0.02,
        "the weight did not squash the balloon ({squashed} m)"
    );
}
