//! Steps a built-in scene N times, for an instruction count of the engine on
//! that scene (before and after an engine change) that does not depend on the
//! machine's load:
//!
//! ```sh
//! cargo build --release -p quiver-scene --example scene_steps
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null \
//!   --toggle-collect='*scene_steps*run*' \
//!   target/release/examples/scene_steps pyramid 300
//! ```
//!
//! Prints an FNV-1a hash of the final positions, so two builds can be checked
//! to compute the same bits, and one of every step's `StepReport` (iterations,
//! largest violation, converged), so they can be checked to report the same;
//! and how many particles sleep at the end. `--no-sleep` steps the scene with
//! sleeping off (every step integrated and solved, as before sleeping existed).

use std::hash::Hasher;
use std::hint::black_box;

use fnv::FnvHasher;

use quiver_physics::World;
use quiver_scene::library;

/// Steps `world`; returns the hash of every step's report, the number of
/// constraint iterations run and the first step after which everything slept.
#[inline(never)]
fn run(world: &mut World, steps: u64) -> (u64, u64, Option<u64>) {
    let (mut reports, mut iterations, mut slept) = (FnvHasher::default(), 0, None);
    for step in 1..=steps {
        let report = black_box(world.step());
        if report.asleep > 0 && report.awake == 0 && slept.is_none() {
            slept = Some(step);
        }
        iterations += u64::from(report.iterations);
        reports.write(&report.iterations.to_le_bytes());
        reports.write(&report.max_violation.to_bits().to_le_bytes());
        reports.write(&[u8::from(report.converged)]);
    }
    (reports.finish(), iterations, slept)
}

fn main() {
    let mut args = std::env::args().skip(1);
    let (Some(name), Some(Ok(steps))) = (args.next(), args.next().map(|a| a.parse::<u64>())) else {
        eprintln!("usage: scene_steps SCENE STEPS [--no-sleep]");
        std::process::exit(2);
    };
    let scene = match library::load_scene(&name) {
        Ok(scene) => scene,
        Err(error) => {
            eprintln!("{error}");
            std::process::exit(2);
        }
    };
    let mut world = match scene.build() {
        Ok(world) => world,
        Err(error) => {
            eprintln!("{error}");
            std::process::exit(2);
        }
    };
    if args.next().as_deref() == Some("--no-sleep") {
        let mut sleep = *world.sleep_settings();
        sleep.enabled = false;
        world.set_sleep_settings(sleep).expect("valid settings");
    }
    let (reports, iterations, slept) = run(&mut world, steps);
    let mut hasher = FnvHasher::default();
    for p in world.particles().positions() {
        for v in [p.x, p.y, p.z] {
            hasher.write(&v.to_bits().to_le_bytes());
        }
    }
    let hash = hasher.finish();
    let slept = slept.map_or_else(|| "never".to_owned(), |s| format!("from step {s}"));
    println!(
        "{name}: {steps} steps, {iterations} iterations, positions fnv1a {hash:#018x}, \
         reports fnv1a {reports:#018x}, {} asleep at the end, all asleep {slept}",
        world.asleep_count()
    );
}
