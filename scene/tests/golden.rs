//! Golden hashes of `box-stack` after 300 steps: any change to the engine's
//! arithmetic (or the scene) changes them. The stack comes to rest and
//! sleeps within those steps (from then on it is not stepped), so the hash
//! with sleeping on differs from the one with sleeping off, which is the
//! stack stepped every step.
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

use std::hash::Hasher;

use fnv::FnvHasher;
use quiver_physics::DVec3;
use quiver_scene::library;

/// `box-stack` after 300 steps of 1/60 s, as the scene ships (sleeping on).
const GOLDEN: u64 = 0xdc03_5b01_52cb_2948;
/// The same with sleeping off.
const GOLDEN_AWAKE: u64 = 0x3960_eb73_70c8_22b6;

fn fnv1a(positions: &[DVec3]) -> u64 {
    let mut hasher = FnvHasher::default();
    for p in positions {
        for v in [p.x, p.y, p.z] {
            hasher.write(&v.to_bits().to_le_bytes());
        }
    }
    hasher.finish()
}

#[test]
fn fnv1a_matches_the_reference_value() {
    // FNV-1a of no bytes is the offset basis; of one zero f64, eight zero bytes.
    assert_eq!(fnv1a(&[]), 0xcbf2_9ce4_8422_2325);
    assert_ne!(fnv1a(&[DVec3::ZERO]), fnv1a(&[DVec3::new(0.0, 0.0, -0.0)]));
}

/// The hash of `box-stack` after 300 steps, with sleeping on or off; and
/// how many of its particles sleep then.
fn box_stack(sleep: bool) -> (u64, usize) {
    let scene = library::load_scene("box-stack").expect("loads");
    let mut world = scene.build().expect("builds");
    let mut settings = *world.sleep_settings();
    settings.enabled = sleep;
    world.set_sleep_settings(settings).expect("valid");
    for _ in 0..300 {
        world.step();
    }
    (fnv1a(world.particles().positions()), world.asleep_count())
}

fn check(name: &str, hash: u64, golden: u64) {
    if std::env::var_os("QUIVER_BLESS").is_some() {
        println!("QUIVER_BLESS: {name} = {hash:#018x}");
        return;
    }
    assert_eq!(
        hash, golden,
        "{name}: box-stack's positions after 300 steps changed: {hash:#018x} (expected \
         {golden:#018x}); if intended, regenerate with QUIVER_BLESS=1 (see this file's header)"
    );
}

#[test]
fn box_stack_after_300_steps_matches_the_golden_hash() {
    let (hash, asleep) = box_stack(true);
    assert_eq!(asleep, 80, "the stack's 80 particles sleep by then");
    check("GOLDEN", hash, GOLDEN);
}

#[test]
fn box_stack_awake_after_300_steps_matches_the_golden_hash() {
    let (hash, asleep) = box_stack(false);
    assert_eq!(asleep, 0);
    check("GOLDEN_AWAKE", hash, GOLDEN_AWAKE);
}
