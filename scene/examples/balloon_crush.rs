//! The `balloon` scene's balloon crushed under a heavy plate at other
//! steppings: how fast its fastest skin particle and its fastest plate
//! particle move (over whole steps and over 0.1 s windows), how well the
//! volume holds, and whether it re-inflates, per setting. The evidence behind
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
    for (substeps, iterations, damping) in [
        (16, 10, base.damping),
        (16, 20, base.damping),
        (16, 40, base.damping),
        (32, 10, base.damping),
        (8, 20, base.damping),
        (16, 10, 0.3),
        (16, 10, 0.5),
    ] {
        let mut settings = base;
        settings.solver.substeps = substeps;
        settings.solver.iterations = iterations;
        settings.damping = damping;
        for (mass, gap) in [(20.0, 0.01), (50.0, 0.0)] {
            let c = crush::crush(settings, scene.dt(), mass, gap);
            println!(
                "{substeps:>2} substeps x {iterations:>2} iterations, damping {damping}: {mass} kg: \
                 per step skin {:.2} / plate {:.2} m/s ({:.2}x), per {} s {:.2} / {:.2} m/s \
                 ({:.2}x), volume within {:.2}%, freed {:.2}%",
                c.skin.step,
                c.plate.step,
                c.skin.step / c.plate.step,
                crush::WINDOW,
                c.skin.window,
                c.plate.window,
                c.skin.window / c.plate.window,
                100.0 * c.worst,
                100.0 * c.freed
            );
        }
    }
}
