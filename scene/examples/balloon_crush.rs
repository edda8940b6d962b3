//! The `balloon` scene's balloon crushed under a heavy plate at other
//! steppings and deformation dampings: how fast its fastest skin particle
//! and its fastest plate particle move (over whole steps and over 0.1 s
//! windows), the worst step against the speed the volume allows, how well
//! the volume holds, and whether it re-inflates, per setting; and at the
//! scene's settings the steps where the skin is fastest, measured against
//! what the volume asks of it. The evidence behind
//! the scene's settings (`scenes/balloon.toml`) and the figures in
//! `scene/tests/balloon.rs`; the measurement is `scene/tests/crush/mod.rs`.
//!
//! `cargo run --release -p quiver-scene --example balloon_crush`

#[path = "../tests/crush/mod.rs"]
mod crush;

use quiver_scene::library;

fn main() {
    let scene = library::load_scene("balloon").expect("loads");
    let base = *scene.settings();
    let balloon = crush::scene_balloon(&scene);
    let scene_damping = balloon.deformation_damping;
    let level = balloon.subdivisions;
    for (mass, gap) in [(20.0, 0.01), (50.0, 0.0)] {
        let c = crush::crush(&balloon, base, scene.dt(), mass, gap);
        let mut fastest: Vec<(usize, &crush::Step)> = c.steps.iter().enumerate().collect();
        fastest.sort_by(|a, b| b.1.skin.total_cmp(&a.1.skin));
        println!("the scene's settings, {mass} kg: the steps where the skin is fastest");
        for (k, step) in fastest.iter().take(3) {
            println!("  step {k:>3}: {}", step.row());
        }
    }
    for (substeps, iterations, damping, deformation, subdivisions) in [
        (16, 10, base.damping, scene_damping, level),
        (16, 10, base.damping, 0.0, level),
        (16, 10, base.damping, 0.2, level),
        (16, 10, base.damping, 0.5, level),
        (16, 20, base.damping, scene_damping, level),
        (32, 10, base.damping, scene_damping, level),
        (16, 5, base.damping, scene_damping, level),
        (16, 10, base.damping, scene_damping, level + 1),
        (16, 20, base.damping, 0.0, level),
        (32, 10, base.damping, 0.0, level),
        (16, 10, 0.5, 0.0, level),
    ] {
        let mut settings = base;
        settings.solver.substeps = substeps;
        settings.solver.iterations = iterations;
        settings.damping = damping;
        let balloon = quiver_physics::builders::BalloonDesc {
            deformation_damping: deformation,
            subdivisions,
            ..balloon
        };
        for (mass, gap) in [(20.0, 0.01), (50.0, 0.0)] {
            let c = crush::crush(&balloon, settings, scene.dt(), mass, gap);
            let (over, _) = c.worst_over_bound(scene.dt());
            println!(
                "{substeps:>2} substeps x {iterations:>2} iterations, damping {damping}, \
                 deformation damping {deformation}, subdivisions {subdivisions}: {mass} kg: \
                 per step skin {:.2} / plate {:.2} m/s ({:.2}x), {over:.3}x the volume's bound, \
                 per {} s {:.2} / {:.2} m/s ({:.2}x), volume within {:.2}%, freed {:.2}%, \
                 {:.4} m into the ground or the plate, {:.3} m short of the reach",
                c.skin.step,
                c.plate.step,
                c.skin.step / c.plate.step,
                crush::WINDOW,
                c.skin.window,
                c.plate.window,
                c.skin.window / c.plate.window,
                100.0 * c.worst,
                100.0 * c.freed,
                c.outside,
                -c.reach,
            );
        }
    }
}
