//! What a settled pile costs once it sleeps: the 200-box pile of
//! `compare/rapier`'s `box_pile` (`builders::box_pile`, 200 cubes of 0.2 m and
//! 0.5 kg, seed 7, poured into an open box 2 m wide, friction 0.5, dt 1/60 s,
//! 4 substeps × 4 iterations) with the default [`SleepSettings`], stepped in
//! two functions of its own so callgrind can count each alone:
//!
//! - `moving` steps from the pour until every box sleeps (step `S`), or for
//!   `--max-steps` (default 1,200, 20 s) if they never all do;
//! - `resting` steps `--rest-steps` more (default 600, 10 s).
//!
//! ```sh
//! cargo build --release -p quiver-physics --example box_pile_rest
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null \
//!   --toggle-collect='*box_pile_rest*moving*' target/release/examples/box_pile_rest
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null \
//!   --toggle-collect='*box_pile_rest*resting*' target/release/examples/box_pile_rest
//! ```
//!
//! `Collected` divided by the step counts printed gives the instructions per
//! step while moving and at rest; the run is deterministic, so both runs stop
//! `moving` at the same step. `--no-sleep` turns sleeping off, for the cost of
//! the same steps when nothing sleeps; `--displacement D` sets
//! [`SleepSettings::displacement`] (m/s), the net creep per second a box
//! may have and still rest.

use std::hint::black_box;

use quiver_physics::{Material, SleepSettings, SolverSettings, World, WorldSettings, builders};

/// Builds the pile; sleeping on unless `sleep` is false.
fn pile(sleep: bool, displacement: Option<f64>) -> World {
    let settings = WorldSettings {
        solver: SolverSettings {
            iterations: 4,
            substeps: 4,
            ..SolverSettings::default()
        },
        ..WorldSettings::default()
    };
    let mut world = World::new(settings, 1.0 / 60.0).expect("valid settings");
    let mut settings = if sleep {
        SleepSettings::default()
    } else {
        SleepSettings::off()
    };
    if let Some(d) = displacement {
        settings.displacement = d;
    }
    world.set_sleep_settings(settings).expect("valid settings");
    let desc = builders::BoxPileDesc {
        count: 200,
        size: 0.2,
        mass: 0.5,
        half_width: 1.0,
        wall_height: 4.0,
        seed: 7,
        material: Material {
            static_friction: 0.5,
            kinetic_friction: 0.4,
            restitution: 0.0,
        },
    };
    builders::box_pile(&mut world, &desc, None).expect("valid pile");
    world
}

/// Steps until every movable particle sleeps or `max` steps have run;
/// returns the steps run and whether everything sleeps.
#[inline(never)]
fn moving(world: &mut World, max: u64) -> (u64, bool) {
    for step in 1..=max {
        let report = black_box(world.step());
        if report.awake == 0 && report.asleep > 0 {
            return (step, true);
        }
    }
    (max, false)
}

/// Steps `steps` more; returns the largest number of awake particles seen.
#[inline(never)]
fn resting(world: &mut World, steps: u64) -> u32 {
    (0..steps)
        .map(|_| black_box(world.step()).awake)
        .max()
        .unwrap_or(0)
}

/// How many movable particles the last substep moved faster than the sleep
/// speed, and the fastest speed (m/s): why an island stays awake. The
/// previous positions are the last substep's, so the speed is over its `h`.
fn speeds(world: &World) -> (usize, f64) {
    let p = world.particles();
    let limit = world.sleep_settings().velocity;
    let speeds: Vec<f64> = p
        .positions()
        .iter()
        .zip(p.previous_positions())
        .zip(p.inverse_masses())
        .filter(|(_, w)| **w > 0.0)
        .map(|((x, x0), _)| (*x - *x0).length() / world.substep_dt())
        .collect();
    let fast = speeds.iter().filter(|&&v| v >= limit).count();
    (fast, speeds.iter().copied().fold(0.0, f64::max))
}

fn main() {
    let (mut max_steps, mut rest_steps, mut sleep) = (1200u64, 600u64, true);
    let mut displacement = None;
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        let mut number = |name: &str| -> u64 {
            match args.next().and_then(|v| v.parse().ok()) {
                Some(v) if v > 0 => v,
                _ => {
                    eprintln!("{name} needs a positive whole number");
                    std::process::exit(2);
                }
            }
        };
        match arg.as_str() {
            "--max-steps" => max_steps = number("--max-steps"),
            "--rest-steps" => rest_steps = number("--rest-steps"),
            "--no-sleep" => sleep = false,
            "--displacement" => match args.next().and_then(|v| v.parse::<f64>().ok()) {
                Some(d) if d > 0.0 && d <= 1.0 => displacement = Some(d),
                _ => {
                    eprintln!("--displacement needs a speed above 0 and at most 1 m/s");
                    std::process::exit(2);
                }
            },
            other => {
                eprintln!(
                    "unknown argument {other}; usage: box_pile_rest [--max-steps 1200] [--rest-steps 600] [--no-sleep] [--displacement 0.01]"
                );
                std::process::exit(2);
            }
        }
    }
    let mut world = pile(sleep, displacement);
    let (steps, slept) = moving(&mut world, max_steps);
    let awake_then = world.particles().len() - world.asleep_count();
    let (fast, fastest) = speeds(&world);
    let most_awake = resting(&mut world, rest_steps);
    let verdict = if slept {
        format!("all asleep from step {steps}")
    } else {
        format!(
            "not all asleep after {steps} steps: {awake_then} particles awake, {fast} of them \
             moving faster than the sleep speed {} m/s, the fastest at {fastest:.4} m/s",
            world.sleep_settings().velocity
        )
    };
    println!(
        "box pile: moving {steps} steps, {verdict}; resting {rest_steps} steps, \
         at most {most_awake} awake, {} asleep at the end",
        world.asleep_count()
    );
}
