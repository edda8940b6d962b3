//! The server's tick with many in-memory players ([`quiver_tests::crowd`]),
//! for callgrind: instruction counts of the step and of the snapshot path do
//! not depend on the machine's load, where the criterion bench
//! (`cargo bench -p quiver-server --bench tick`) does. Prints, for each
//! player count, the median and the worst wall time of the timed ticks,
//! each per player, the datagrams sent and the bytes per player per
//! snapshot, and what each client's choice went through per snapshot: the
//! entities within its interest radius, those looked at, those due and
//! those chosen (with their estimated bits).
//!
//! Each player's snapshot goes on its own tick of the snapshot period
//! (`server/src/core/stagger.rs`), so every tick sends some: the median is
//! what a tick costs, the worst what the tick rate has to hold (the tick's
//! peak, what its p99 follows). Read the worst against a tick budget (the
//! issue's 4 ms on one thread and 2.5 ms on two at 1,000 players), and
//! against the worst of the same run with `--client-kbps 0
//! --interest-radius 0` (the shared encodings of the whole world, every
//! client on the period's first tick) for its 1.2×. Without per-client
//! snapshots the median is a tick without one.
//!
//! ```sh
//! cargo build --release -p quiver-tests --example snapshot_tick
//! target/release/examples/snapshot_tick --players 100,1000,10000
//! valgrind --tool=callgrind --toggle-collect='*ServerCore::step_once*' \
//!     target/release/examples/snapshot_tick --players 1000 --ticks 20
//! ```
//!
//! Flags: see [`USAGE`] (`--help` prints it).

use std::time::Instant;

use std::hash::Hasher;

use anyhow::{Context, Result, bail};
use fnv::FnvHasher;
use quiver_physics::stats::median;
use quiver_scene::library;
use quiver_server::core::{ServerConfig, Tally};
use quiver_tests::crowd::Crowd;

/// What `--help` prints.
const USAGE: &str = "\
usage: snapshot_tick [FLAG VALUE]...
  --scene NAME          built-in scene (default: playground up to its player
                        capacity, arena-10k beyond: the same density over ten
                        times the area)
  --players N[,N...]    player counts, a row each (default 1000)
  --ticks N             ticks timed (default 20), after
  --settle N            ticks untimed (default 120)
  --client-kbps K       per-client budget (default: the server's)
  --interest-radius M   interest radius, m (default: the server's; 0: none)
  --threads N           threads of the snapshot path and the step (default 1)
  --digest 1            also print, per row, an FNV-1a digest of every
                        particle's position bits after the run and one of
                        every datagram sent with its client: equal digests
                        across builds or thread counts mean the same world
                        and the same bytes on the wire
Prints per row the median and the worst timed tick (ms, and per player).
";

#[derive(Debug)]
struct Args {
    scene: Option<String>,
    players: Vec<usize>,
    ticks: usize,
    settle: usize,
    client_kbps: Option<u32>,
    interest_radius: Option<f64>,
    threads: usize,
    digest: bool,
}

fn parse_args() -> Result<Args> {
    let mut args = Args {
        scene: None,
        players: vec![1000],
        ticks: 20,
        settle: 120,
        client_kbps: None,
        interest_radius: None,
        threads: 1,
        digest: false,
    };
    let mut argv = std::env::args().skip(1);
    while let Some(flag) = argv.next() {
        if flag == "--help" || flag == "-h" {
            print!("{USAGE}");
            std::process::exit(0);
        }
        let value = argv
            .next()
            .with_context(|| format!("{flag} needs a value"))?;
        let number = |what: &str| -> Result<f64> {
            value
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v >= 0.0)
                .with_context(|| format!("{what} `{value}` is not a non-negative number"))
        };
        match flag.as_str() {
            "--scene" => args.scene = Some(value.clone()),
            "--players" => {
                args.players = value
                    .split(',')
                    .map(|n| n.trim().parse::<usize>())
                    .collect::<Result<_, _>>()
                    .with_context(|| format!("--players `{value}` is not a list of counts"))?;
            }
            "--ticks" => args.ticks = number("--ticks")? as usize,
            "--settle" => args.settle = number("--settle")? as usize,
            "--client-kbps" => args.client_kbps = Some(number("--client-kbps")? as u32),
            "--interest-radius" => args.interest_radius = Some(number("--interest-radius")?),
            "--threads" => args.threads = number("--threads")?.max(1.0) as usize,
            "--digest" => args.digest = number("--digest")? > 0.0,
            other => bail!("unknown flag {other}"),
        }
    }
    if let Some(n) = args.players.iter().find(|n| !(1..=20_000).contains(*n)) {
        bail!("--players {n} is not in 1..=20000");
    }
    Ok(args)
}

/// The scene `players` play on unless `--scene` says: the playground while
/// they fit in it, else the arena.
fn scene_for(args: &Args, players: usize) -> Result<String> {
    if let Some(scene) = &args.scene {
        return Ok(scene.clone());
    }
    let playground = library::load_scene("playground").context("loading the playground")?;
    let capacity = playground.avatar().map_or(0, |a| a.max_players as usize);
    Ok(if players <= capacity {
        "playground".into()
    } else {
        "arena-10k".into()
    })
}

fn main() -> Result<()> {
    let args = parse_args()?;
    let mut config = ServerConfig::default();
    if let Some(kbps) = args.client_kbps {
        config.client_kbps = kbps;
    }
    if let Some(radius) = args.interest_radius {
        config.interest_radius = Some(radius);
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()
        .context("building the thread pool")?;
    println!(
        "| players | scene | threads | median tick (ms) | per player (µs) | worst tick (ms) | per player (µs) | datagrams / bytes per player per snapshot | per client per snapshot: near / looked / due / chosen (bits) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for &players in &args.players {
        let scene = scene_for(&args, players)?;
        pool.install(|| measure(&args, &scene, players, config.clone()));
    }
    Ok(())
}

/// One row: `players` on `scene`, `--ticks` timed after `--settle`.
fn measure(args: &Args, scene: &str, players: usize, config: ServerConfig) {
    let mut crowd = Crowd::new(scene, players, config, args.settle);
    let mut ticks = Vec::new();
    let (mut datagrams, mut bytes, mut snapshots) = (0usize, 0usize, 0usize);
    let mut tally = Tally::default();
    let mut wire = FnvHasher::default();
    for _ in 0..args.ticks {
        crowd.prepare();
        let start = Instant::now();
        let sent = if args.digest {
            crowd.step_with(|client, bytes| {
                wire.write(&client.to_le_bytes());
                wire.write(bytes);
            })
        } else {
            crowd.step()
        };
        ticks.push(start.elapsed().as_secs_f64() * 1e3);
        datagrams += sent.datagrams;
        bytes += sent.bytes;
        snapshots += sent.clients;
        if sent.clients > 0 {
            tally += crowd.server.snapshot_tally();
        }
    }
    let per_snapshot = |n: usize| n as f64 / snapshots.max(1) as f64;
    let worst = ticks.iter().copied().fold(0.0, f64::max);
    let typical = median(&mut ticks);
    let per_player = |ms: f64| ms * 1e3 / players as f64;
    let per_client = |n: u64| n as f64 / tally.clients.max(1) as f64;
    println!(
        "| {players} | {scene} | {} | {typical:.3} | {:.2} | {worst:.3} | {:.2} | {:.2} / {:.0} | {:.0} / {:.0} / {:.0} / {:.1} ({:.0}) |",
        args.threads,
        per_player(typical),
        per_player(worst),
        per_snapshot(datagrams),
        per_snapshot(bytes),
        per_client(tally.near),
        per_client(tally.looked),
        per_client(tally.due),
        per_client(tally.chosen),
        per_client(tally.bits),
    );
    if args.digest {
        let mut hasher = FnvHasher::default();
        for p in crowd.server.world().particles().positions() {
            for v in [p.x, p.y, p.z] {
                hasher.write(&v.to_bits().to_le_bytes());
            }
        }
        println!(
            "digest {players} players: world {:#018x}, datagrams {:#018x}",
            hasher.finish(),
            wire.finish()
        );
    }
}
