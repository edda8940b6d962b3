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
/// plate riding with it, 50 kg 1.51 against 1.75 m/s; per step 1.98 against
/// 1.77 and 2.36 against 2.12 m/s, 2.83 and 2.61 times without the scene's
/// deformation damping).
#[test]
fn a_crushed_balloon_holds_its_volume_throws_nothing_and_reinflates() {
    let scene = library::load_scene("balloon").expect("loads");
    let balloon = crush::scene_balloon(&scene);
    for (mass, gap) in [(20.0, 0.01), (50.0, 0.0)] {
        let c = crush::crush(&balloon, *scene.settings(), scene.dt(), mass, gap);
        println!(
            "{mass} kg from {gap} m: skin {:?}, plate {:?}, volume within {:.2}%, freed {:.2}%",
            c.skin,
            c.plate,
            100.0 * c.worst,
            100.0 * c.freed
        );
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

/// Nothing leaves the balloon: under the 20 and 50 kg plates no skin
/// particle's sphere sinks more than 5 mm into the ground or into the plate
/// over it (the contacts' own give: 0 mm at the scene's settings), and none
/// gets farther from the skin's centre than the skin can reach, its
/// meridian laid flat (`π r (1 + slack) / 2`, 0.86 m). The seed's uniform
/// scaling of the volume at 4 substeps threw the skin at up to 17,000 m/s:
/// 6 and 16 cm into the plate, 42 and 282 m beyond the reach (2026-12-18).
#[test]
fn a_crushed_balloon_keeps_its_skin_between_the_plate_and_the_ground() {
    let scene = library::load_scene("balloon").expect("loads");
    let balloon = crush::scene_balloon(&scene);
    for (mass, gap) in [(20.0, 0.01), (50.0, 0.0)] {
        let c = crush::crush(&balloon, *scene.settings(), scene.dt(), mass, gap);
        println!(
            "{mass} kg: {:.4} m in, {:.3} m short of the reach",
            c.outside, -c.reach
        );
        assert!(
            c.outside <= 0.005,
            "{mass} kg: a skin particle {} m into the ground or the plate",
            c.outside
        );
        assert!(
            c.reach <= 0.0,
            "{mass} kg: a skin particle {} m beyond the skin's reach",
            c.reach
        );
    }
}

/// Over every step under the 20 and 50 kg plates the fastest skin particle
/// moves no faster than the volume allows: a skin point carried down at the
/// plate's speed `v` while the rim of the affinely squashed balloon moves
/// out at `R v / (2H)` (`crush`'s notes), `√(v² + (R v / 2H)²)`, the largest
/// of the last 0.1 s, plus 10%. Here the plate's patch stays smaller than
/// the free skin (`R < 2H`), so the volume asks the rim for less than the
/// plate's speed, and the bound is 1.09–1.10 times the plate's; the
/// fastest particle is one of the icosphere's five-linked vertices one ring
/// outside the plate's patch, moving along the skin, not out: 1.03 and 1.08
/// times the bound (1.15 and 1.08 times its own step's: the 20 kg plate
/// slows in that step) (`cargo run --release -p quiver-scene --example
/// balloon_crush`, 2026-12-18; with an equal share of the skin's mass per
/// particle instead of its area's, 1.13 and 1.16; without the scene's
/// deformation damping 5.3 and 3.7; a 642-particle skin, 0.99 and 1.06).
/// The 10% is that coarse mesh's rim: its particles there are 13–15 cm
/// apart, a third of the patch's radius.
#[test]
fn a_crushed_balloons_skin_moves_no_faster_than_its_volume_asks() {
    let scene = library::load_scene("balloon").expect("loads");
    let balloon = crush::scene_balloon(&scene);
    for (mass, gap) in [(20.0, 0.01), (50.0, 0.0)] {
        let c = crush::crush(&balloon, *scene.settings(), scene.dt(), mass, gap);
        let (ratio, step) = c.worst_over_bound(scene.dt());
        println!("{mass} kg: {ratio:.3} times the bound: {}", step.row());
        assert!(
            ratio <= 1.1,
            "{mass} kg: the skin at {ratio:.3} times the volume's bound: {}",
            step.row()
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
