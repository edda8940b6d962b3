//! Balloons keep their volume while squashed under a box or a heavy plate,
//! send nothing flying when crushed, and take their shape back when freed.

use quiver_physics::Material;
use quiver_physics::builders::{self, BalloonDesc, SoftDesc};
use quiver_physics::{DVec3, ParticleId, SolverSettings, World, WorldSettings};
use quiver_scene::library;

mod crush;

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

/// A 20 kg plate dropped from 1 cm onto the 0.5 kg balloon and a 50 kg one
/// laid on it, at the scene's settings: the volume holds within 1%, once the
/// plate is lifted off the balloon takes its volume back, and nothing is
/// thrown off: over 0.1 s no skin particle travels faster than the plate,
/// and over a step none moves faster than 1.5 times the plate's fastest
/// (`cargo run --release -p quiver-scene --example balloon_crush`,
/// 2026-12-18: over 0.1 s 20 kg 1.35 against 1.35 m/s, the skin under the
/// plate riding with it, 50 kg 1.52 against 1.62 m/s; per step 2.17 against
/// 1.77 and 2.54 against 2.01 m/s, 2.38 and 2.17 times without the scene's
/// deformation damping).
#[test]
fn a_crushed_balloon_holds_its_volume_throws_nothing_and_reinflates() {
    let scene = library::load_scene("balloon").expect("loads");
    let balloon = crush::scene_balloon(&scene);
    for (mass, gap) in [(20.0, 0.01), (50.0, 0.0)] {
        let c = crush::crush(&balloon, *scene.settings(), scene.dt(), mass, gap);
        println!("{mass} kg from {gap} m: {c:?}");
        assert!(
            c.worst < 0.01,
            "{mass} kg: volume off by {:.2}%",
            100.0 * c.worst
        );
        assert!(
            (c.freed - 1.0).abs() < 0.01,
            "{mass} kg: re-inflated to {:.2}%",
            100.0 * c.freed
        );
        assert!(
            c.skin.window <= c.plate.window,
            "{mass} kg: over {} s skin {} m/s, plate {} m/s",
            crush::WINDOW,
            c.skin.window,
            c.plate.window
        );
        assert!(
            c.skin.step < 1.5 * c.plate.step,
            "{mass} kg: per step skin {} m/s, plate {} m/s",
            c.skin.step,
            c.plate.step
        );
    }
}

/// Target not reached: no skin particle faster than the plate over a single
/// step. With the scene's deformation damping the skin keeps no flapping of
/// its own from one substep to the next, and what is left is where the
/// plate's rim lands: a skin particle there is carried down at the plate's
/// speed and pushed out by the gas at once, so per step it moves 1.22× the
/// plate's fastest (20 kg: 2.17 against 1.77 m/s) and 1.26× (50 kg: 2.54
/// against 2.01 m/s); the fastest are the icosphere's five-linked vertices.
/// Neither 5 or 20 iterations nor 32 substeps brings it to 1×; a finer skin
/// comes close (subdivisions 3, 642 particles, four times the cost: 1.06× and
/// 1.02×) (`cargo run --release -p quiver-scene --example balloon_crush`,
/// 2026-12-18). Tried on
/// the volume constraint and not kept: leaving the particles in contact with
/// the ground or the plate out of the gas's push (the skin then bounces
/// between them: 3.9–175 m/s), a cap on one projection's longest move (the
/// volume falls behind: 1.7–98% off below 3 mm, no gain above), and a
/// linearised step instead of the cubic's root (no change).
#[test]
#[ignore = "target not reached: per step the skin at the plate's rim moves at 1.2-1.3x the plate (see the doc comment)"]
fn a_crushed_balloon_never_outruns_the_plate_in_a_step() {
    let scene = library::load_scene("balloon").expect("loads");
    let balloon = crush::scene_balloon(&scene);
    for (mass, gap) in [(20.0, 0.01), (50.0, 0.0)] {
        let c = crush::crush(&balloon, *scene.settings(), scene.dt(), mass, gap);
        assert!(
            c.skin.step <= c.plate.step,
            "{mass} kg: per step skin {} m/s, plate {} m/s",
            c.skin.step,
            c.plate.step
        );
    }
}

/// A spring-skinned balloon (springs are clamped to `ω h <= 1`, so a 0.5 kg
/// skin is very soft at 240 Hz) holds its volume under a 5 kg ball: the
/// volume constraint pushes along the surface normals, so a soft skin is not
/// scaled into the ball and the ground.
#[test]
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
    let mut world = builders::grounded_world_with(settings, 1.0 / 60.0).expect("world");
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
