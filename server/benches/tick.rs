//! One server tick with 100, 1,000 and 10,000 connected (in-memory) players
//! ([`quiver_tests::crowd`]): every player's input decoded and applied, the
//! world stepped, and the snapshots of the players whose turn it is
//! captured, chosen, split into datagrams and queued (each player's on its
//! own tick of the snapshot period: 30 snapshots/s at 60 Hz, half the
//! players on each tick). Every tick is timed alike. 100 and 1,000
//! players play on `playground`; 1,000 and 10,000 on `arena-10k`, ten
//! playground cells at the playground's density, so 10,000 against 1,000
//! there says how the cost per player grows with the crowd. Each case's
//! throughput is its players, so criterion's elements/s is one over the
//! cost per player per tick. Also 1,000 on `playground` with no budget and
//! no radius (shared encodings of the whole world) and with the budget
//! alone, and the snapshot capture and encoding alone.
//!
//! `cargo bench -p quiver-server --bench tick`

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{BenchmarkGroup, Criterion, Throughput, criterion_group, criterion_main};
use quiver_protocol::datagram::EncodedSnapshot;
use quiver_server::core::ServerConfig;
use quiver_tests::crowd::Crowd;
use quiver_tests::harness::MAX_DATAGRAM;

/// Ticks in which the players spread out from their spawn points first.
const SETTLE: usize = 120;

/// Times `iterations` consecutive ticks of `crowd`.
fn timed_ticks(crowd: &mut Crowd, iterations: u64) -> Duration {
    let mut timed = Duration::ZERO;
    for _ in 0..iterations {
        crowd.prepare();
        let start = Instant::now();
        black_box(crowd.step());
        timed += start.elapsed();
    }
    timed
}

/// The ticks of `players` on `scene` under `config`, named `name`.
fn bench_crowd(
    group: &mut BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    scene: &str,
    players: usize,
    config: ServerConfig,
) {
    let mut crowd = Crowd::new(scene, players, config, SETTLE);
    group.throughput(Throughput::Elements(players as u64));
    group.bench_function(format!("{name}-tick"), |b| {
        b.iter_custom(|iterations| timed_ticks(&mut crowd, iterations))
    });
    assert_eq!(crowd.server.players(), players, "players were dropped");
}

fn bench_tick(c: &mut Criterion) {
    let mut group = c.benchmark_group("server-tick");
    group.sample_size(10);
    for (scene, players) in [
        ("playground", 100),
        ("playground", 1000),
        ("arena-10k", 1000),
        ("arena-10k", 10_000),
    ] {
        let name = format!("{scene}-{players}-players-defaults");
        bench_crowd(&mut group, &name, scene, players, ServerConfig::default());
    }
    for (name, client_kbps) in [
        ("playground-1000-players-no-budget-no-radius", 0),
        ("playground-1000-players-256-kbps-no-radius", 256),
    ] {
        let config = ServerConfig {
            client_kbps,
            interest_radius: Some(0.0),
            ..ServerConfig::default()
        };
        bench_crowd(&mut group, name, "playground", 1000, config);
    }
    group.finish();
}

fn bench_snapshot(c: &mut Criterion) {
    let crowd = Crowd::new("playground", 1000, ServerConfig::default(), SETTLE);
    let world = crowd.server.world();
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
