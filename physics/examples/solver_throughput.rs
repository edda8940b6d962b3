//! Distance projections per second on a 100×100 cloth (structural + shear, 10
//! Gauss-Seidel iterations per step), the engine's step against a bare
//! hand-written loop of the same projection, **interleaved** trial by trial so
//! that a noisy shared machine slows both alike. Prints the median of each and
//! their ratio.
//!
//! `cargo run --release -p quiver-physics --example solver_throughput [trials]`

use std::hint::black_box;
use std::time::Instant;

use quiver_physics::constraints::ConstraintSet;
use quiver_physics::{ConstraintOrder, SolverKind};

#[path = "../benches/support/cloth.rs"]
mod support;

use quiver_physics::stats::median;
use support::{ITERATIONS, SIDE, bare_sweep, cloth_world};

fn main() {
    let trials: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(40);
    let mut engine = cloth_world(SolverKind::GaussSeidel, ConstraintOrder::Batched);
    let distances = engine
        .constraints()
        .distance
        .as_ref()
        .expect("cloth has distances");
    let projections = (distances.len() * ITERATIONS as usize) as f64;
    let batched: Vec<(u32, u32, f64)> = distances
        .solve_order()
        .iter()
        .map(|c| (c.a, c.b, c.length))
        .collect();
    let plain: Vec<(u32, u32, f64)> = distances
        .constraints()
        .iter()
        .map(|c| (c.a, c.b, c.length))
        .collect();
    let inv_mass = engine.particles().inverse_masses().to_vec();
    let mut pos = engine.particles().positions().to_vec();
    let constraint_count = distances.len();
    let (mut engine_rate, mut bare_rate, mut plain_rate) = (Vec::new(), Vec::new(), Vec::new());
    let mut relax_rate = Vec::new();
    for _ in 0..trials {
        let start = Instant::now();
        black_box(engine.step());
        engine_rate.push(projections / start.elapsed().as_secs_f64());
        let start = Instant::now();
        black_box(engine.relax(ITERATIONS));
        relax_rate.push(projections / start.elapsed().as_secs_f64());
        let start = Instant::now();
        for _ in 0..ITERATIONS {
            bare_sweep(&mut pos, &inv_mass, &batched);
        }
        black_box(&pos);
        bare_rate.push(projections / start.elapsed().as_secs_f64());
        let start = Instant::now();
        for _ in 0..ITERATIONS {
            bare_sweep(&mut pos, &inv_mass, &plain);
        }
        black_box(&pos);
        plain_rate.push(projections / start.elapsed().as_secs_f64());
    }
    let mut ratios: Vec<f64> = engine_rate
        .iter()
        .zip(&bare_rate)
        .map(|(e, b)| e / b)
        .collect();
    println!(
        "cloth {SIDE}x{SIDE}, {constraint_count} distance constraints, {ITERATIONS} iterations, {trials} interleaved trials"
    );
    println!(
        "engine step (batched Gauss-Seidel): {:>7.1} M projections/s (median)",
        median(&mut engine_rate) / 1e6
    );
    println!(
        "engine relax (sweeps only):         {:>7.1} M projections/s (median)",
        median(&mut relax_rate) / 1e6
    );
    println!(
        "bare loop, batched order:           {:>7.1} M projections/s (median)",
        median(&mut bare_rate) / 1e6
    );
    println!(
        "bare loop, plain order:             {:>7.1} M projections/s (median)",
        median(&mut plain_rate) / 1e6
    );
    println!(
        "engine / bare batched:              {:>7.2} (median of per-trial ratios)",
        median(&mut ratios)
    );
}
