//! Steps a built-in scene N times, for an instruction count of the engine on
//! that scene (before and after an engine change) that does not depend on the
//! machine's load:
//!
//! ```sh
//! cargo build --release -p quiver-shared --example scene_steps
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null \
//!   --toggle-collect='*scene_steps*run*' \
//!   target/release/examples/scene_steps pyramid 300
//! ```
//!
//! Prints an FNV-1a hash of the final positions, so two builds can be checked
//! to compute the same bits.

use std::hint::black_box;

use quiver_shared::World;
use quiver_shared::scene::library;

#[inline(never)]
fn run(world: &mut World, steps: u64) {
    for _ in 0..steps {
        black_box(world.step());
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let (Some(name), Some(Ok(steps))) = (args.next(), args.next().map(|a| a.parse::<u64>())) else {
        eprintln!("usage: scene_steps SCENE STEPS");
        std::process::exit(2);
    };
    let scene = match library::load_scene(&name) {
        Ok(scene) => scene,
        Err(error) => {
            eprintln!("{error}");
            std::process::exit(2);
        }
    };
    let mut world = match scene.build() {
        Ok(world) => world,
        Err(error) => {
            eprintln!("{error}");
            std::process::exit(2);
        }
    };
    run(&mut world, steps);
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for p in world.particles().positions() {
        for v in [p.x, p.y, p.z] {
            for byte in v.to_bits().to_le_bytes() {
                hash ^= u64::from(byte);
                hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
            }
        }
    }
    println!("{name}: {steps} steps, positions fnv1a {hash:#018x}");
}
