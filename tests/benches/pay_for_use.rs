//! "Model only what a scene requires": the step time of `rope-bridge` in the
//! engine, where every other feature (collision, springs, forces, rigid bodies,
//! Jacobi, stage timing) is compiled in but unused, against the same rope
//! stripped to exactly what it needs (`quiver_tests::bare_rope`, bit-identical
//! results), in one run. Beside them, what the dt-change correction
//! (`World::set_dt`) costs on the same world.
//!
//! `cargo bench -p quiver-tests --bench pay_for_use`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use quiver_physics::World;

use quiver_tests::bare_rope::{self, BareRope};

/// Into the swing, so the ropes are taut and the solver works.
fn rope_bridge() -> World {
    bare_rope::rope_bridge_after(60)
}

/// The two paths compute the same bits (as `server/tests/tradeoff.rs` tests):
/// checked here too, so the bench never compares different work.
fn assert_bit_identical() {
    let mut engine = rope_bridge();
    let mut bare = BareRope::from_world(&engine);
    for _ in 0..120 {
        engine.step();
        bare.step();
    }
    assert_eq!(
        engine.particles().positions(),
        bare.positions(),
        "the stripped loop no longer computes what the engine does"
    );
}

fn bench_step(c: &mut Criterion) {
    assert_bit_identical();
    let mut group = c.benchmark_group("rope-bridge-step");
    let mut engine = rope_bridge();
    let mut bare = BareRope::from_world(&engine);
    group.bench_function("engine (World::step)", |b| {
        b.iter(|| black_box(engine.step()))
    });
    group.bench_function("stripped (bare rope loop)", |b| {
        b.iter(|| {
            bare.step();
            black_box(bare.positions());
        })
    });
    group.finish();
}

fn bench_dt_change(c: &mut Criterion) {
    let mut group = c.benchmark_group("rope-bridge-dt-change");
    let mut world = rope_bridge();
    let (a, b) = (1.0 / 60.0, 1.0 / 30.0);
    let mut flip = false;
    group.bench_function("World::set_dt (the correction)", |bench| {
        bench.iter(|| {
            flip = !flip;
            world.set_dt(if flip { b } else { a }).expect("valid step");
        })
    });
    group.finish();
}

criterion_group!(benches, bench_step, bench_dt_change);
criterion_main!(benches);
