//! `rope-bridge` stepped N times by the engine (`World::step`) or by the same
//! rope stripped to what it needs (`quiver_tests::bare_rope`, the
//! `pay_for_use` bench's bare loop), for an instruction count that does not
//! depend on the machine's load. Each path runs in its own function, so
//! callgrind can count it alone:
//!
//! ```sh
//! cargo build --release -p quiver-tests --example rope_bridge_steps
//! for path in engine bare; do
//!   valgrind --tool=callgrind --callgrind-out-file=/dev/null \
//!     --toggle-collect='*rope_bridge_steps*run_*' \
//!     target/release/examples/rope_bridge_steps $path 20000
//! done
//! ```
//!
//! (`Collected` in callgrind's summary is the count for the N steps.) After
//! the run both paths' positions are compared against each other, so the two
//! counts are for the same work.
//!
//! `rope_bridge_steps time [trials]` times both instead, **interleaved**: each
//! trial runs 1,000 steps of one path, then 1,000 of the other (alternating
//! which goes first), so a noisy shared machine slows both alike; it prints
//! the median step time of each and their ratio.

use std::hint::black_box;
use std::time::Instant;

use quiver_physics::World;
use quiver_physics::stats::median;

use quiver_tests::bare_rope::{self, BareRope};

/// The bridge into its swing, as the bench starts it: ropes taut, solver busy.
fn rope_bridge() -> World {
    bare_rope::rope_bridge_after(60)
}

#[inline(never)]
fn run_engine(world: &mut World, steps: u64) {
    for _ in 0..steps {
        black_box(world.step());
    }
}

#[inline(never)]
fn run_bare(bare: &mut BareRope, steps: u64) {
    for _ in 0..steps {
        bare.step();
        black_box(bare.positions());
    }
}

/// Steps per timed trial.
const TRIAL_STEPS: u64 = 1_000;

/// Interleaved trials of both paths; prints medians (µs per step) and ratio.
fn time_both(world: &mut World, bare: &mut BareRope, trials: u64) {
    let (mut engine_us, mut bare_us) = (Vec::new(), Vec::new());
    let per_step = |start: Instant| start.elapsed().as_secs_f64() * 1e6 / TRIAL_STEPS as f64;
    for trial in 0..trials {
        for path in [trial % 2, 1 - trial % 2] {
            let start = Instant::now();
            if path == 0 {
                run_engine(world, TRIAL_STEPS);
                engine_us.push(per_step(start));
            } else {
                run_bare(bare, TRIAL_STEPS);
                bare_us.push(per_step(start));
            }
        }
    }
    let (engine, bare) = (median(&mut engine_us), median(&mut bare_us));
    println!(
        "{trials} interleaved trials of {TRIAL_STEPS} steps: engine {engine:.3} µs/step, \
         bare {bare:.3} µs/step, engine / bare {:.3}",
        engine / bare
    );
}

fn usage() -> ! {
    eprintln!("usage: rope_bridge_steps [engine STEPS | bare STEPS | time TRIALS]");
    std::process::exit(2);
}

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args.next().unwrap_or_else(|| "engine".to_owned());
    let count: u64 = match args.next().map(|a| a.parse()) {
        None if path == "time" => 200,
        None => 20_000,
        Some(Ok(n)) => n,
        Some(Err(_)) => usage(),
    };
    let mut world = rope_bridge();
    let mut bare = BareRope::from_world(&world);
    match path.as_str() {
        "engine" => {
            run_engine(&mut world, count);
            for _ in 0..count {
                bare.step();
            }
        }
        "bare" => {
            run_bare(&mut bare, count);
            for _ in 0..count {
                world.step();
            }
        }
        "time" => time_both(&mut world, &mut bare, count),
        _ => usage(),
    }
    let identical = world.particles().positions() == bare.positions();
    println!("{path}: bit-identical to the other path: {identical}");
    if !identical {
        std::process::exit(1);
    }
}
