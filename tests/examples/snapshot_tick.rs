//! The server's tick with many in-memory players ([`quiver_tests::crowd`]),
//! for callgrind: instruction counts of the step and of the snapshot path do
//! not depend on the machine's load, where the criterion bench
//! (`cargo bench -p quiver-server --bench tick`) does. Prints the median
//! wall time of the ticks with and without a snapshot, the datagrams sent
//! and the bytes per player per snapshot.
//!
//! ```sh
//! cargo build --release -p quiver-tests --example snapshot_tick
//! valgrind --tool=callgrind --toggle-collect='*ServerCore::step_once*' \
//!     target/release/examples/snapshot_tick --players 1000 --ticks 20
//! ```
//!
//! Flags: `--scene NAME` (built-in, default `playground`), `--players N`,
//! `--ticks N` (timed, after `--settle N` untimed), `--client-kbps K` and
//! `--interest-radius M` (the server's defaults unless given), `--threads N`
//! (the snapshot path's thread pool).

use std::time::Instant;

use anyhow::{Context, Result, bail};
use quiver_physics::stats::median;
use quiver_server::core::ServerConfig;
use quiver_tests::crowd::Crowd;

#[derive(Debug)]
struct Args {
    scene: String,
    players: usize,
    ticks: usize,
    settle: usize,
    client_kbps: Option<u32>,
    interest_radius: Option<f64>,
    threads: usize,
}

fn parse_args() -> Result<Args> {
    let mut args = Args {
        scene: "playground".into(),
        players: 1000,
        ticks: 20,
        settle: 120,
        client_kbps: None,
        interest_radius: None,
        threads: 1,
    };
    let mut argv = std::env::args().skip(1);
    while let Some(flag) = argv.next() {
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
            "--scene" => args.scene = value.clone(),
            "--players" => args.players = number("--players")? as usize,
            "--ticks" => args.ticks = number("--ticks")? as usize,
            "--settle" => args.settle = number("--settle")? as usize,
            "--client-kbps" => args.client_kbps = Some(number("--client-kbps")? as u32),
            "--interest-radius" => args.interest_radius = Some(number("--interest-radius")?),
            "--threads" => args.threads = number("--threads")?.max(1.0) as usize,
            other => bail!("unknown flag {other}"),
        }
    }
    if !(1..=20_000).contains(&args.players) {
        bail!("--players {} is not in 1..=20000", args.players);
    }
    Ok(args)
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
    pool.install(|| {
        let mut crowd = Crowd::new(&args.scene, args.players, config, args.settle);
        let (mut with, mut without) = (Vec::new(), Vec::new());
        let (mut datagrams, mut bytes, mut snapshots) = (0usize, 0usize, 0usize);
        for _ in 0..args.ticks {
            crowd.prepare();
            let start = Instant::now();
            let sent = crowd.step();
            let ms = start.elapsed().as_secs_f64() * 1e3;
            if sent.datagrams > 0 {
                with.push(ms);
                datagrams += sent.datagrams;
                bytes += sent.bytes;
                snapshots += 1;
            } else {
                without.push(ms);
            }
        }
        let per_player = |n: usize| n as f64 / (snapshots.max(1) * crowd.players()) as f64;
        println!(
            "{} on {}, {} threads: tick with a snapshot {:.3} ms, without {:.3} ms (medians of {} and {}); \
             {:.2} datagrams and {:.0} bytes per player per snapshot",
            crowd.players(),
            args.scene,
            args.threads,
            median(&mut with),
            median(&mut without),
            with.len(),
            without.len(),
            per_player(datagrams),
            per_player(bytes),
        );
    });
    Ok(())
}
