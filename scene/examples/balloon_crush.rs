//! The `balloon` scene's balloon crushed under a heavy plate at other
//! steppings: how fast its fastest skin particle and its fastest plate
//! particle move, and how well the volume holds, per setting. The evidence
//! behind the scene's settings (`scenes/balloon.toml`) and the figure in
//! `scene/tests/balloon.rs`.
//!
//! `cargo run --release -p quiver-scene --example balloon_crush`
//!
//! Speeds are each particle's velocity over its last substep, the most any
//! particle reached over 3 s; the volume's worst relative error from 1 s on.

use quiver_physics::builders::{self, BalloonUnderPlate};
use quiver_physics::{ParticleId, World, WorldSettings};
use quiver_scene::library;

fn fastest(world: &World, particles: &[ParticleId]) -> f64 {
    particles
        .iter()
        .map(|&p| world.velocity(p).expect("particle").length())
        .fold(0.0, f64::max)
}

/// (fastest skin, fastest plate, worst volume error) under `mass` kg dropped
/// from `gap` m, at `settings`.
fn crush(settings: WorldSettings, dt: f64, mass: f64, gap: f64) -> (f64, f64, f64) {
    let BalloonUnderPlate {
        mut world,
        balloon,
        plate,
    } = builders::balloon_under_plate(settings, dt, mass, gap).expect("balloon under a plate");
    let steps_per_second = (1.0 / dt).round() as usize;
    let rest = world
        .constraints()
        .volume
        .as_ref()
        .expect("a balloon")
        .constraints()[0]
        .rest_volume;
    let (_, triangles) = builders::icosphere(2);
    let volume = |w: &World| {
        let p = w.particles().positions();
        let at = |i: u32| p[balloon[i as usize].index()];
        triangles
            .iter()
            .map(|t| at(t[0]).dot(at(t[1]).cross(at(t[2]))))
            .sum::<f64>()
            / 6.0
    };
    let (mut skin, mut weight, mut worst) = (0.0f64, 0.0f64, 0.0f64);
    for step in 0..3 * steps_per_second {
        world.step();
        skin = skin.max(fastest(&world, &balloon));
        weight = weight.max(fastest(&world, &plate));
        if step >= steps_per_second {
            worst = worst.max((volume(&world) / rest - 1.0).abs());
        }
    }
    (skin, weight, worst)
}

fn main() {
    let scene = library::load_scene("balloon").expect("loads");
    let base = *scene.settings();
    for (substeps, iterations, damping) in [
        (16, 10, base.damping),
        (16, 20, base.damping),
        (16, 40, base.damping),
        (32, 10, base.damping),
        (8, 20, base.damping),
        (16, 10, 1.0),
    ] {
        let mut settings = base;
        settings.solver.substeps = substeps;
        settings.solver.iterations = iterations;
        settings.damping = damping;
        for (mass, gap) in [(20.0, 0.01), (50.0, 0.0)] {
            let (skin, plate, worst) = crush(settings, scene.dt(), mass, gap);
            println!(
                "{substeps:>2} substeps x {iterations:>2} iterations, damping {damping}: {mass} kg: \
                 skin {skin:.2} m/s, plate {plate:.2} m/s ({:.1}x), volume within {:.2}%",
                skin / plate,
                100.0 * worst
            );
        }
    }
}
