//! Step cost of a settled sphere pile at 1k, 4k, 16k and 64k balls (the
//! criterion group `sphere-pile-scaling` in one quick run): each pile is ~14
//! layers deep (box half width ∝ √n), 1 substep × 4 iterations at 60 Hz.
//!
//! Every pile is built and settled first (120 untimed steps). Then, in each of
//! `--rounds` rounds, every pile in turn takes one untimed step (its data back
//! into cache) and `--steps` timed ones, so that all sizes share the machine's
//! load alike. Printed: medians over all timed steps of the wall time per step,
//! per ball and against the first size, and of the collide and solve stages.
//!
//! `cargo run --release -p quiver-physics --example pile_scaling [--rounds N] [--steps N] [balls...]`

use std::time::Instant;

use quiver_physics::Material;
use quiver_physics::{SleepSettings, SolverSettings, StageClock, World, WorldSettings, builders};

struct Clock(Instant);
impl StageClock for Clock {
    fn now_ns(&self) -> u64 {
        self.0.elapsed().as_nanos() as u64
    }
}

/// The timed figures of one pile, in ms, one entry per timed step.
#[derive(Default)]
struct Samples {
    wall: Vec<f64>,
    collide: Vec<f64>,
    solve: Vec<f64>,
}

/// The median of timed samples.
fn median(values: &[f64]) -> f64 {
    quiver_physics::stats::median(&mut values.to_vec())
}

fn settled_pile(balls: usize) -> World {
    let settings = WorldSettings {
        solver: SolverSettings {
            iterations: 4,
            ..SolverSettings::default()
        },
        ..WorldSettings::default()
    };
    let mut world = World::new(settings, 1.0 / 60.0).expect("valid settings");
    // The cost of stepping a pile, so it may not sleep.
    world
        .set_sleep_settings(SleepSettings::off())
        .expect("valid settings");
    let half = (balls as f64 / 4096.0).sqrt();
    builders::open_box(&mut world, half, 3.0, Material::default()).expect("box");
    builders::pile(&mut world, balls, 0.05, 0.1, half, 7).expect("pile");
    for _ in 0..120 {
        world.step();
    }
    world
}

fn main() {
    let (mut rounds, mut steps, mut sizes) = (5, 5, Vec::new());
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        let mut number = |what: &str| -> usize {
            let value = args.next().and_then(|v| v.parse().ok());
            value.unwrap_or_else(|| panic!("{what} needs a number"))
        };
        match arg.as_str() {
            "--rounds" => rounds = number("--rounds"),
            "--steps" => steps = number("--steps"),
            _ => sizes.push(arg.parse().expect("a ball count")),
        }
    }
    if sizes.is_empty() {
        sizes = vec![1024, 4096, 16384, 65536];
    }
    let clock = Clock(Instant::now());
    let mut worlds: Vec<World> = sizes.iter().map(|&n| settled_pile(n)).collect();
    let mut samples: Vec<Samples> = sizes.iter().map(|_| Samples::default()).collect();
    for _ in 0..rounds {
        for (world, samples) in worlds.iter_mut().zip(&mut samples) {
            world.step();
            for _ in 0..steps {
                let start = Instant::now();
                let report = world.step_timed(&clock);
                samples.wall.push(start.elapsed().as_secs_f64() * 1e3);
                if let Some(t) = report.timings {
                    samples.collide.push(t.collide_ns as f64 / 1e6);
                    samples.solve.push(t.solve_ns as f64 / 1e6);
                }
            }
        }
    }
    println!("{rounds} rounds × {steps} timed steps per pile, medians");
    let mut base = None;
    for ((balls, world), samples) in sizes.iter().zip(&worlds).zip(&samples) {
        let contacts = world
            .constraints()
            .contact
            .as_ref()
            .map_or(0, |c| c.contacts().len());
        let wall = median(&samples.wall);
        let per_ball = wall / *balls as f64;
        let relative = per_ball / *base.get_or_insert(per_ball);
        println!(
            "{balls:>6} balls: {wall:8.2} ms/step, {:.3} µs/ball ({relative:.2}x the first), collide {:.2} ms, solve {:.2} ms, {:.2} contacts/ball",
            per_ball * 1e3,
            median(&samples.collide),
            median(&samples.solve),
            contacts as f64 / *balls as f64
        );
    }
}
