//! A digest of every byte the server and its clients exchange over a seeded
//! session in the harness, and of every view the clients draw: two builds that
//! print the same digests put the same bytes on the wire and show the same
//! world. For checking that a change meant to keep behaviour keeps it.
//!
//! `cargo run --release -p quiver-tests --example wire_digest`
//!
//! Three server settings (no budget; the default 256 kbit/s budget; the budget
//! with a 10 m interest radius), six clients each over a 40 ms link with 2%
//! loss and jitter, moving, jumping and grabbing on a fixed pattern, for 8 s.

use std::hash::Hasher;
use std::time::Duration;

use fnv::FnvHasher;
use quiver_client::core::{ClientTransmit, Controls};
use quiver_scene::{Scene, library};
use quiver_server::core::{ServerConfig, ServerCore, Transmit};
use quiver_tests::harness::{Harness, Sent};
use quiver_tests::link::LinkConfig;

fn server(client_kbps: u32, interest_radius: f64) -> ServerCore {
    let source = library::builtin(library::DEFAULT).expect("the default scene");
    let world = Scene::from_str(source, library::DEFAULT)
        .and_then(|s| s.build())
        .expect("the default scene builds");
    let config = ServerConfig {
        max_clients: 8,
        adaptive_tick_rate: false,
        client_kbps,
        interest_radius: Some(interest_radius),
        ..ServerConfig::default()
    };
    ServerCore::new(config, source.to_string(), world).expect("server")
}

/// The controls of client `k` at frame `frame`.
fn controls(k: usize, frame: u64) -> Controls {
    let phase = (frame / 90 + k as u64) % 4;
    let movement = match phase {
        0 => [1.0, 0.0, 0.0],
        1 => [0.0, 0.0, 1.0],
        2 => [-0.7, 0.0, 0.7],
        _ => [0.0, 0.0, 0.0],
    };
    Controls {
        movement,
        jump: frame % 150 == (k as u64 * 17) % 150,
        grab: (frame / 200 + k as u64).is_multiple_of(3),
    }
}

/// Runs one session; returns the digests of (server → clients, clients →
/// server, views).
fn session(client_kbps: u32, interest_radius: f64) -> (u64, u64, u64) {
    let link = LinkConfig {
        latency: Duration::from_millis(20),
        jitter: Duration::from_millis(3),
        loss: 0.02,
        ..LinkConfig::PERFECT
    };
    let mut harness = Harness::new(server(client_kbps, interest_radius), 11);
    for k in 0..6 {
        harness.add_client(&format!("p{k}"), link);
    }
    let (mut down, mut up, mut views) = (
        FnvHasher::default(),
        FnvHasher::default(),
        FnvHasher::default(),
    );
    let dt = Duration::from_micros(4_167);
    let mut frame = 0u64;
    while harness.now < Duration::from_secs(8) {
        let now = harness.now;
        for (k, peer) in harness.peers.iter_mut().enumerate() {
            peer.core.update(now, controls(k, frame));
            let view = peer.core.view(now);
            for b in &view.bodies {
                for v in b.position.to_array() {
                    views.write(&v.to_bits().to_le_bytes());
                }
            }
            if let Some(a) = &view.avatar {
                for v in a.position.to_array() {
                    views.write(&v.to_bits().to_le_bytes());
                }
            }
        }
        harness.step_observed(dt, |sent| match sent {
            Sent::Client(ClientTransmit::Control(bytes) | ClientTransmit::Datagram(bytes)) => {
                up.write(bytes);
            }
            Sent::Client(ClientTransmit::Close(reason)) => up.write(reason.as_bytes()),
            Sent::Server(Transmit::Datagram { client, bytes }) => {
                down.write(&client.to_le_bytes());
                down.write(bytes);
            }
            Sent::Server(Transmit::Control { client, frame }) => {
                down.write(&client.to_le_bytes());
                down.write(frame);
            }
            Sent::Server(Transmit::Close { client, reason }) => {
                down.write(&client.to_le_bytes());
                down.write(reason.as_bytes());
            }
        });
        frame += 1;
    }
    (down.finish(), up.finish(), views.finish())
}

fn main() {
    for (kbps, radius) in [(0, 0.0), (256, 0.0), (256, 10.0)] {
        let (down, up, views) = session(kbps, radius);
        println!(
            "client_kbps {kbps:>3} interest_radius {radius:>4}: down {down:#018x} up {up:#018x} views {views:#018x}"
        );
    }
}
