//! Most-violated-first against the insertion order on the `box-stack`
//! scene: what the option is kept as. It is not the default because it
//! saves nothing where it was meant to: on the stack it takes more
//! iterations to reach a residual, on a 50-link chain about the same, and
//! each of its iterations pays a violation pass and a sort (docs/scenes.md,
//! `order`; `scene/examples/solver_order.rs` measures iterations and time).

use quiver_physics::ConstraintOrder;
use quiver_scene::library;

/// Iterations `box-stack` takes over its first 30 steps to a 1e-4 m
/// residual (at most 1,000 a substep), sleeping off, visiting in `order`.
fn stack_iterations(order: ConstraintOrder) -> u64 {
    let scene = library::load_scene("box-stack").expect("loads");
    let mut solver = scene.settings().solver;
    solver.order = order;
    solver.tolerance = 1e-4;
    solver.iterations = 1000;
    let scene = scene.with_stepping(solver, scene.dt()).expect("valid");
    let mut world = scene.build().expect("builds");
    let mut sleep = *world.sleep_settings();
    sleep.enabled = false;
    world.set_sleep_settings(sleep).expect("valid");
    let mut total = 0;
    for _ in 0..30 {
        let report = world.step();
        assert!(report.converged, "{order:?}: {report:?}");
        total += u64::from(report.iterations);
    }
    total
}

#[test]
fn most_violated_first_takes_more_iterations_on_a_stack() {
    let sequential = stack_iterations(ConstraintOrder::Sequential);
    let most_violated = stack_iterations(ConstraintOrder::MostViolatedFirst);
    println!(
        "box-stack, 30 steps: sequential {sequential}, most-violated-first {most_violated} iterations"
    );
    assert!(
        most_violated > sequential,
        "most-violated-first took {most_violated} iterations, sequential {sequential}: it now \
         saves some, and docs/scenes.md says otherwise"
    );
}
