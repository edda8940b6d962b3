//! A bot's prediction world (playground, players only: the static geometry
//! and the avatar, no other player near) stepped N ticks with a
//! wandering input, in a function of its own so callgrind can count it:
//!
//! ```sh
//! cargo build --release -p quiver-client --example prediction_steps
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null \
//!   --toggle-collect='*prediction_steps*run_steps*' \
//!   target/release/examples/prediction_steps 600
//! ```
//!
//! (`Collected` over N is the instructions one predicted tick costs a bot.)

use std::hint::black_box;

use quiver_client::core::prediction::{PredictionScope, Predictor};
use quiver_protocol::avatar::AvatarSpec;
use quiver_protocol::datagram::Input;
use quiver_scene::{Scene, library};

#[inline(never)]
fn run_steps(predictor: &mut Predictor, first_tick: u64, ticks: u64) {
    for k in 0..ticks {
        let tick = first_tick + k;
        let angle = tick as f32 * 0.01;
        predictor.step(Input {
            sequence: tick as u32,
            tick,
            movement: [angle.cos(), 0.0, angle.sin()],
            jump: tick.is_multiple_of(120),
            grab: false,
        });
        black_box(predictor.position());
    }
}

fn main() -> anyhow::Result<()> {
    let ticks: u64 = match std::env::args().nth(1) {
        Some(text) => text.parse()?,
        None => 600,
    };
    let source =
        library::builtin(library::DEFAULT).ok_or_else(|| anyhow::anyhow!("no default scene"))?;
    let scene = Scene::from_str(source, "playground")?;
    let scene_particles = scene.build()?.particle_count() as u32;
    let mut predictor = Predictor::new(
        scene.static_only().build()?,
        1.0 / 60.0,
        scene_particles,
        AvatarSpec::default(),
        PredictionScope::Players,
        scene_particles,
    )?;
    // At playground's first spawn point; settle onto the ground first.
    predictor.place_avatar(quiver_physics::DVec3::new(8.0, 1.0, 0.0));
    run_steps(&mut predictor, 1, 60);
    run_steps(&mut predictor, 61, ticks);
    println!("{ticks} ticks, avatar at {:?}", predictor.position());
    Ok(())
}
