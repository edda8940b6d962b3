//! The stripped rope loop the `pay_for_use` bench compares the engine with
//! (`quiver_tests::bare_rope`) does the engine's work, bit for bit.

use quiver_tests::bare_rope;

#[test]
fn stripped_rope_loop_is_bit_identical_to_the_engine() {
    // The "pay only for what you use" bench compares these two: they must do
    // the same work.
    let mut world = bare_rope::rope_bridge_after(1);
    let mut bare = bare_rope::BareRope::from_world(&world);
    for _ in 0..120 {
        world.step();
        bare.step();
    }
    assert_eq!(world.particles().positions(), bare.positions());
}
