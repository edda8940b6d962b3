//! One server tick with 100 and 1,000 connected (in-memory) players on the
//! `playground` scene: every player's input decoded and applied, the world
//! stepped, and, every second tick (30 snapshots/s at 60 Hz), a snapshot
//! captured, split into datagrams and queued for every player. One criterion
//! iteration is two ticks, so the figure per tick is half the time shown;
//! `1000-players-snapshot-tick-alone` times only the tick that snapshots.
//! Also the snapshot capture + encoding alone.
//!
//! `cargo bench -p quiver-server --bench tick`

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use quiver_protocol::datagram::EncodedSnapshot;
use quiver_scene::library;
use quiver_server::core::{ServerConfig, ServerCore, Transmit};

const MAX_DATAGRAM: usize = 1160;
/// One 60 Hz tick: the time the inputs arrive at advances by it, so that the
/// per-connection rate limits see a player's 60 inputs a second.
const TICK: Duration = Duration::from_micros(16_667);

/// A playground server with `players` joined, each sent at most
/// `client_kbps` (0: no budget, the whole world to everyone, the most
/// bytes); returns it and one input datagram per player (pushing in a
/// direction of its own).
fn server_with(
    players: usize,
    client_kbps: u32,
    interest_radius: Option<f64>,
) -> (ServerCore, Vec<(u32, Vec<u8>)>, Duration) {
    let scene = library::load_scene("playground").expect("built-in scene");
    let source = library::builtin("playground")
        .expect("built-in scene")
        .to_string();
    let world = scene.build().expect("playground builds");
    let config = ServerConfig {
        max_clients: players,
        adaptive_tick_rate: false,
        client_kbps,
        interest_radius,
        ..ServerConfig::default()
    };
    let mut server = ServerCore::new(config, source, world).expect("valid server");
    let inputs = quiver_tests::harness::join_players(&mut server, players);
    assert_eq!(server.players(), players);
    // Let the players spread out from their spawn points first.
    let mut now = Duration::ZERO;
    for _ in 0..120 {
        now += TICK;
        for (client, bytes) in &inputs {
            server.handle_datagram(now, *client, bytes);
        }
        server.step_once();
        while server.poll_transmit().is_some() {}
    }
    (server, inputs, now)
}

fn bench_tick(c: &mut Criterion) {
    let mut group = c.benchmark_group("server-tick-playground");
    group.sample_size(20);
    for players in [100usize, 1000] {
        let (mut server, inputs, mut now) = server_with(players, 0, Some(0.0));
        group.bench_function(format!("{players}-players-2-ticks-1-snapshot"), |b| {
            b.iter(|| {
                let mut bytes = 0usize;
                for _ in 0..2 {
                    now += TICK;
                    for (client, input) in &inputs {
                        server.handle_datagram(now, *client, input);
                    }
                    server.step_once();
                    while let Some(t) = server.poll_transmit() {
                        if let Transmit::Datagram { bytes: b, .. } = t {
                            bytes += b.len();
                        }
                    }
                }
                black_box(bytes)
            })
        });
    }
    // The heavier of the two ticks alone: the one that sends the snapshot;
    // on the server's defaults (a 256 kbit/s budget and the scene's interest
    // radius: each client its own choice of what is near it), with no
    // budget and no radius (shared encodings of the whole world), and with
    // the budget alone (each client's accumulators over the whole world).
    for (name, client_kbps, interest_radius) in [
        ("1000-players-snapshot-tick-alone-defaults", 256, None),
        ("1000-players-snapshot-tick-alone-no-budget", 0, Some(0.0)),
        (
            "1000-players-snapshot-tick-alone-256-kbps-no-radius",
            256,
            Some(0.0),
        ),
    ] {
        snapshot_tick_alone(&mut group, name, client_kbps, interest_radius);
    }
    group.finish();
}

fn snapshot_tick_alone(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    client_kbps: u32,
    interest_radius: Option<f64>,
) {
    let (mut server, inputs, mut now) = server_with(1000, client_kbps, interest_radius);
    group.bench_function(name, |b| {
        b.iter_custom(|iterations| {
            let mut timed = Duration::ZERO;
            for _ in 0..iterations {
                for _ in 0..2 {
                    now += TICK;
                    let start = std::time::Instant::now();
                    for (client, input) in &inputs {
                        server.handle_datagram(now, *client, input);
                    }
                    server.step_once();
                    let mut datagrams = 0usize;
                    while server.poll_transmit().is_some() {
                        datagrams += 1;
                    }
                    assert!(server.players() == 1000, "players were dropped");
                    if datagrams > 0 {
                        timed += start.elapsed();
                    }
                }
            }
            timed
        })
    });
}

fn bench_snapshot(c: &mut Criterion) {
    let (server, _, _) = server_with(1000, 0, Some(0.0));
    let world = server.world();
    let mut group = c.benchmark_group("snapshot-encoding-playground-1000-players");
    let body = quiver_server::core::capture_snapshot(world);
    group.bench_function("capture", |b| {
        b.iter(|| black_box(quiver_server::core::capture_snapshot(world)))
    });
    group.bench_function("encode-full-into-datagrams", |b| {
        b.iter(|| {
            black_box(EncodedSnapshot::encode(1, 0.0, &body, None, MAX_DATAGRAM).expect("fits"))
        })
    });
    let encoded = EncodedSnapshot::encode(1, 0.0, &body, None, MAX_DATAGRAM).expect("fits");
    group.bench_function("one-client-headers", |b| {
        b.iter(|| {
            for part in 0..encoded.parts.len() {
                black_box(encoded.datagram(part, 7).expect("encodes"));
            }
        })
    });
    group.finish();
}

criterion_group!(benches, bench_tick, bench_snapshot);
criterion_main!(benches);
