//! The cloth of the solver benchmarks, shared by `benches/constraints.rs` and
//! `examples/solver_throughput.rs` (each includes this file with `#[path]`):
//! a 100×100 cloth with structural and shear rods hung by two corners, and the
//! bare hand-written projection loop it is measured against.

use quiver_physics::{
    ConstraintOrder, DVec3, SleepSettings, SolverKind, SolverSettings, World, WorldSettings,
    builders,
};

pub const SIDE: usize = 100;
pub const ITERATIONS: u32 = 10;

/// The cloth after 30 steps of hanging, so its constraints keep working;
/// it may not sleep, so every step solves it.
pub fn cloth_world(solver: SolverKind, order: ConstraintOrder) -> World {
    let settings = WorldSettings {
        solver: SolverSettings {
            iterations: ITERATIONS,
            solver,
            order,
            ..SolverSettings::default()
        },
        ..WorldSettings::default()
    };
    let mut world = World::new(settings, 1.0 / 60.0).expect("valid settings");
    world
        .set_sleep_settings(SleepSettings::off())
        .expect("valid settings");
    let ids = builders::cloth(
        &mut world,
        DVec3::new(0.0, 5.0, 0.0),
        SIDE,
        SIDE,
        0.02,
        0.01,
        true,
    )
    .expect("cloth builds");
    world.add_pin(ids[0], None).expect("pin");
    world.add_pin(ids[SIDE - 1], None).expect("pin");
    for _ in 0..30 {
        world.step();
    }
    world
}

/// The same mass-weighted distance projection with no engine around it, over
/// `(a, b, length)` triples.
pub fn bare_sweep(pos: &mut [DVec3], inv_mass: &[f64], constraints: &[(u32, u32, f64)]) {
    for &(a, b, length) in constraints {
        let (a, b) = (a as usize, b as usize);
        let (wa, wb) = (inv_mass[a], inv_mass[b]);
        let delta = pos[a] - pos[b];
        let current = delta.length();
        let w = wa + wb;
        if current > 1e-12 && w > 0.0 {
            let correction = delta * ((current - length) / (current * w));
            pos[a] -= correction * wa;
            pos[b] += correction * wb;
        }
    }
}
