//! Same input, same bits: a scene run twice (scenes that sleep among them),
//! and the Jacobi solver on rayon pools of one and two threads.

use quiver_physics::{DVec3, SolverKind, World};
use quiver_scene::library;

fn run(name: &str, steps: usize, jacobi: bool) -> Vec<DVec3> {
    let scene = library::load_scene(name).expect("loads");
    let mut world: World = scene.build().expect("builds");
    if jacobi {
        let mut solver = world.settings().solver;
        solver.solver = SolverKind::Jacobi;
        world.set_solver(solver).expect("jacobi");
    }
    for _ in 0..steps {
        world.step();
    }
    world.particles().positions().to_vec()
}

fn bits(positions: &[DVec3]) -> Vec<[u64; 3]> {
    positions
        .iter()
        .map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
        .collect()
}

#[test]
fn library_scenes_run_twice_give_the_same_bits() {
    for name in [
        "playground",
        "ragdoll-drop",
        "balloon",
        "box-stack",
        "cloth-flag",
    ] {
        assert_eq!(
            bits(&run(name, 120, false)),
            bits(&run(name, 120, false)),
            "{name} differs between two runs"
        );
    }
}

#[test]
fn scenes_that_sleep_give_the_same_bits_twice() {
    for (name, steps) in [("sphere-pile", 90), ("box-stack", 120), ("pyramid", 60)] {
        let run = || {
            let mut world = library::load_scene(name)
                .expect("loads")
                .build()
                .expect("builds");
            for _ in 0..steps {
                world.step();
            }
            assert_eq!(world.asleep_count(), world.particle_count(), "{name}");
            bits(world.particles().positions())
        };
        assert_eq!(run(), run(), "{name} differs between two runs");
    }
}

#[test]
fn jacobi_is_bit_identical_on_one_and_two_threads() {
    let pool = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool")
    };
    // The pile is big enough for the Jacobi solver to go parallel.
    for (name, steps) in [("sphere-pile", 30), ("playground", 60)] {
        let one = pool(1).install(|| run(name, steps, true));
        let two = pool(2).install(|| run(name, steps, true));
        assert!(one.iter().all(|p| p.is_finite()));
        assert_eq!(bits(&one), bits(&two), "{name}: 1 and 2 threads differ");
    }
}
