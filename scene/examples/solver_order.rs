//! Gauss-Seidel's visiting orders against each other on a 50-link chain and
//! on the `box-stack` scene: iterations to a residual and wall time, each
//! order's runs **interleaved** trial by trial so that a loaded machine slows
//! all alike. Prints, per scene and order, the constraint iterations the run
//! took (the same every trial: the engine is deterministic), the medians of
//! the wall time per step, and each order's ratios to `sequential`.
//!
//! `cargo run --release -p quiver-scene --example solver_order [trials]`
//!
//! Each run steps 2 s (120 steps of 1/60 s) with tolerance 1e-4 m and at
//! most 1,000 iterations a substep, so the count is what the order needs to
//! reach the residual, not the scene's fixed budget; steps whose last
//! substep stopped at the cap are counted.

use std::time::Instant;

use quiver_physics::ConstraintOrder;
use quiver_physics::stats::median;
use quiver_scene::{Scene, library};

/// 50 rods of 0.1 m pinned at one end, released horizontal: it falls and
/// whips, so every step has violation all along it.
const CHAIN: &str = r#"
[world]
dt = 0.016666666666666666

[[body]]
kind = "rope"
start = [0, 0, 0]
end = [5, 0, 0]
segments = 50
mass = 1.0
pin_start = true
"#;

const ORDERS: [(ConstraintOrder, &str); 3] = [
    (ConstraintOrder::Sequential, "sequential"),
    (ConstraintOrder::Batched, "batched"),
    (ConstraintOrder::MostViolatedFirst, "most-violated-first"),
];

/// Steps `scene` at `order` for 2 s: (iterations in all, steps that did not
/// reach the residual, wall seconds per step).
fn run(scene: &Scene, order: ConstraintOrder) -> (u64, u32, f64) {
    let mut solver = scene.settings().solver;
    solver.order = order;
    solver.tolerance = 1e-4;
    solver.iterations = 1000;
    let scene = scene
        .with_stepping(solver, scene.dt())
        .expect("valid stepping");
    let mut world = scene.build().expect("builds");
    let mut sleep = *world.sleep_settings();
    // Resting boxes would stop being solved; the point is the solve.
    sleep.enabled = false;
    world.set_sleep_settings(sleep).expect("valid");
    let (mut iterations, mut capped) = (0u64, 0);
    let start = Instant::now();
    for _ in 0..120 {
        let report = world.step();
        iterations += u64::from(report.iterations);
        capped += u32::from(!report.converged);
    }
    (iterations, capped, start.elapsed().as_secs_f64() / 120.0)
}

fn main() {
    let trials: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(11);
    let chain = Scene::from_str(CHAIN, "chain-50").expect("the chain parses");
    let stack = library::load_scene("box-stack").expect("box-stack loads");
    for (name, scene) in [("chain-50", &chain), ("box-stack", &stack)] {
        let mut times = vec![Vec::new(); ORDERS.len()];
        let mut counts = vec![(0, 0); ORDERS.len()];
        for _ in 0..trials {
            for (k, (order, _)) in ORDERS.iter().enumerate() {
                let (iterations, capped, seconds) = run(scene, *order);
                counts[k] = (iterations, capped);
                times[k].push(seconds);
            }
        }
        let medians: Vec<f64> = times.iter_mut().map(|t| median(t)).collect();
        for (k, (_, label)) in ORDERS.iter().enumerate() {
            let (iterations, capped) = counts[k];
            println!(
                "{name:<10} {label:<20} {iterations:>6} iterations ({:.2}x), {capped:>3} of 120 \
                 steps at the cap, median {:.3} ms/step ({:.2}x), {trials} trials",
                iterations as f64 / counts[0].0 as f64,
                1e3 * medians[k],
                medians[k] / medians[0],
            );
        }
    }
}
