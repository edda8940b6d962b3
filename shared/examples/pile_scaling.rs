//! Step cost of a settled sphere pile at 1k, 4k, 16k and 64k balls (the
//! criterion group `sphere-pile-scaling` in one quick run): each pile is ~14
//! layers deep (box half width ∝ √n), 1 substep × 4 iterations, 120 untimed
//! steps, then the median of 15 timed steps, with the median of each stage.
//!
//! `cargo run --release -p quiver-shared --example pile_scaling [balls...]`

use std::time::Instant;

use quiver_shared::collision::Material;
use quiver_shared::{SolverSettings, StageClock, World, WorldSettings, builders};

struct Clock(Instant);
impl StageClock for Clock {
    fn now_ns(&self) -> u64 {
        self.0.elapsed().as_nanos() as u64
    }
}

fn main() {
    let clock = Clock(Instant::now());
    let mut base = None;
    // Sizes may be given on the command line (for profiling one size alone).
    let mut sizes: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    if sizes.is_empty() {
        sizes = vec![1024, 4096, 16384, 65536];
    }
    for balls in sizes {
        let settings = WorldSettings {
            solver: SolverSettings {
                iterations: 4,
                ..SolverSettings::default()
            },
            ..WorldSettings::default()
        };
        let mut world = World::new(settings, 1.0 / 60.0).expect("valid settings");
        let half = (balls as f64 / 4096.0).sqrt();
        builders::open_box(&mut world, half, 3.0, Material::default()).expect("box");
        builders::pile(&mut world, balls, 0.05, 0.1, half, 7).expect("pile");
        for _ in 0..120 {
            world.step();
        }
        let mut times = Vec::new();
        let (mut collide, mut solve) = (Vec::new(), Vec::new());
        for _ in 0..15 {
            let start = Instant::now();
            let report = world.step_timed(&clock);
            times.push(start.elapsed().as_secs_f64() * 1e3);
            if let Some(t) = report.timings {
                collide.push(t.collide_ns as f64 / 1e6);
                solve.push(t.solve_ns as f64 / 1e6);
            }
        }
        let median_of = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied().unwrap_or(0.0)
        };
        let (collide, solve) = (median_of(collide), median_of(solve));
        times.sort_by(f64::total_cmp);
        let contacts = world
            .constraints()
            .contact
            .as_ref()
            .map_or(0, |c| c.contacts().len());
        let median = times[times.len() / 2];
        let per_ball = median / balls as f64;
        let relative = per_ball / *base.get_or_insert(per_ball);
        println!(
            "{balls:>6} balls: {median:8.2} ms/step, {:.3} µs/ball ({relative:.2}x the 1k cost), collide {:.2} ms, solve {:.2} ms (medians), {:.2} contacts/ball",
            per_ball * 1e3,
            collide,
            solve,
            contacts as f64 / balls as f64
        );
    }
}
