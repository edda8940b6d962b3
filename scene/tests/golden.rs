//! A golden hash of `box-stack` after 300 steps: any change to the engine's
//! arithmetic (or the scene) changes it.
//!
//! The hash is FNV-1a (64 bit) over the little-endian bytes of `to_bits()` of
//! x, y, z of every particle, in particle order. When a change is intended,
//! regenerate it with
//!
//! ```text
//! QUIVER_BLESS=1 cargo test -p quiver-scene --test golden -- --nocapture
//! ```
//!
//! which prints the new value instead of failing; paste it into `GOLDEN` and
//! say in the commit why the bits changed (see docs/scenes.md, "Golden hashes").

use quiver_physics::DVec3;
use quiver_scene::library;

/// `box-stack` after 300 steps of 1/60 s.
const GOLDEN: u64 = 0x1daa_8c10_d4da_0e79;

fn fnv1a(positions: &[DVec3]) -> u64 {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for p in positions {
        for v in [p.x, p.y, p.z] {
            for byte in v.to_bits().to_le_bytes() {
                hash ^= u64::from(byte);
                hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
            }
        }
    }
    hash
}

#[test]
fn fnv1a_matches_the_reference_value() {
    // FNV-1a of no bytes is the offset basis; of one zero f64, eight zero bytes.
    assert_eq!(fnv1a(&[]), 0xcbf2_9ce4_8422_2325);
    assert_ne!(fnv1a(&[DVec3::ZERO]), fnv1a(&[DVec3::new(0.0, 0.0, -0.0)]));
}

#[test]
fn box_stack_after_300_steps_matches_the_golden_hash() {
    let scene = library::load_scene("box-stack").expect("loads");
    let mut world = scene.build().expect("builds");
    for _ in 0..300 {
        world.step();
    }
    let hash = fnv1a(world.particles().positions());
    if std::env::var_os("QUIVER_BLESS").is_some() {
        println!("QUIVER_BLESS: box-stack golden hash = {hash:#018x}");
        return;
    }
    assert_eq!(
        hash, GOLDEN,
        "box-stack's positions after 300 steps changed: {hash:#018x} (expected {GOLDEN:#018x}); \
         if intended, regenerate with QUIVER_BLESS=1 (see this file's header)"
    );
}
