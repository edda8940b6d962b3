//! `quiver-client load --shard K/N` and `quiver-client report merge`: two
//! load processes on loopback against one server (in this process) play as
//! one load of distinct bots, and their merged report counts what both
//! counted, its percentiles read from the merged histograms. Every wait is
//! bounded; the processes are killed if they overrun.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use quiver_client::swarm::Report;
use quiver_protocol::fingerprint;
use quiver_protocol::stats::Histogram;
use quiver_server::net::Identity;
use quiver_server::net::driver::Server;

const CLIENT: &str = env!("CARGO_BIN_EXE_quiver-client");
const BOTS_PER_SHARD: usize = 4;

fn load(addr: &str, pin: &str, shard: &str, report: &Path) -> Result<Child> {
    let report = report.to_str().context("UTF-8 path")?;
    let bots = BOTS_PER_SHARD.to_string();
    Command::new(CLIENT)
        .args([
            "--threads",
            "1",
            "load",
            "--server",
            addr,
            "--cert-sha256",
            pin,
        ])
        .args(["--bots", &bots, "--ramp", "0", "--duration", "4", "--quiet"])
        .args(["--predict", "none", "--shard", shard, "--report", report])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .context("starting quiver-client load")
}

/// Waits at most `limit` for `child`, killing it after; its output.
fn finish(mut child: Child, limit: Duration) -> Result<String> {
    let end = Instant::now() + limit;
    while child.try_wait()?.is_none() {
        if Instant::now() > end {
            child.kill()?;
            bail!("quiver-client ran past {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let output = child.wait_with_output()?;
    let text = String::from_utf8_lossy(&output.stdout).to_string()
        + &String::from_utf8_lossy(&output.stderr);
    if !output.status.success() {
        bail!("quiver-client failed: {text}");
    }
    Ok(text)
}

fn read(path: &Path) -> Result<Report> {
    Ok(serde_json::from_str(&std::fs::read_to_string(path)?)?)
}

fn p99(h: &Histogram) -> f64 {
    h.quantile(0.99).min(h.max())
}

#[test]
fn two_load_processes_merge_into_one_report_of_all_their_bots() -> Result<()> {
    let dir = quiver_tests::scratch_dir("shards");
    let identity = Identity::load_or_create(&dir)?;
    let pin = fingerprint::to_hex(&identity.fingerprint());
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()?;
    let core = quiver_tests::harness::playground_server(2 * BOTS_PER_SHARD + 2);
    let server = {
        let _guard = runtime.enter();
        Server::bind("127.0.0.1:0".parse()?, core, &identity)?
    };
    let addr = server.local_addr()?.to_string();
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let (_commands, command_rx) = tokio::sync::mpsc::channel(1);
    let serving = runtime.spawn(server.run(command_rx, async move {
        let _ = stopped.await;
    }));

    let (a, b, merged) = (dir.join("a.json"), dir.join("b.json"), dir.join("all.json"));
    let first = load(&addr, &pin, "1/2", &a)?;
    let second = load(&addr, &pin, "2/2", &b)?;
    let limit = Duration::from_secs(60);
    let (out_a, out_b) = (finish(first, limit)?, finish(second, limit)?);
    let _ = stop.send(());
    let summary = runtime.block_on(serving)?;

    let merge = Command::new(CLIENT)
        .args(["report", "merge"])
        .arg(&a)
        .arg(&b)
        .arg("--report")
        .arg(&merged)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()?;
    let out_merge = finish(merge, Duration::from_secs(20))?;
    let (a, b, all) = (read(&a)?, read(&b)?, read(&merged)?);
    println!("{out_a}\n{out_b}\n{out_merge}");
    println!(
        "server: {} joins, {} snapshot datagrams",
        summary.joins, summary.snapshot_datagrams
    );

    // Distinct bots: every one joined (a name or client id used twice would
    // have been refused or replaced).
    assert_eq!((a.connected, b.connected), (BOTS_PER_SHARD, BOTS_PER_SHARD));
    assert_eq!(summary.joins, 2 * BOTS_PER_SHARD as u64);
    assert_eq!(a.shards, ["1/2"]);
    assert_eq!(all.shards, ["1/2", "2/2"]);
    // Counts add.
    assert_eq!(all.bots, a.bots + b.bots);
    assert_eq!(all.connected, a.connected + b.connected);
    assert_eq!(
        all.snapshots_received,
        a.snapshots_received + b.snapshots_received
    );
    assert_eq!(
        all.snapshots_expected,
        a.snapshots_expected + b.snapshots_expected
    );
    assert!(all.snapshots_received > 0);
    assert!(all.snapshots_received <= summary.snapshot_datagrams);
    let (ha, hb, hall) = (&a.histograms, &b.histograms, &all.histograms);
    assert_eq!(hall.rtt_ms.count(), ha.rtt_ms.count() + hb.rtt_ms.count());
    assert_eq!(
        hall.snapshot_interval_ms.count(),
        ha.snapshot_interval_ms.count() + hb.snapshot_interval_ms.count()
    );
    // Percentiles of the merged histograms, not averages of the parts'.
    let mut both = ha.rtt_ms.clone();
    both.merge(&hb.rtt_ms);
    assert_eq!(all.rtt_ms.p99, p99(&both));
    assert_eq!(all.rtt_ms.max, a.rtt_ms.max.max(b.rtt_ms.max));
    assert!((all.bot_seconds - (a.bot_seconds + b.bot_seconds)).abs() < 1e-9);
    assert!((all.cpu_s - (a.cpu_s + b.cpu_s)).abs() < 1e-9);
    assert_eq!(all.prediction, "none");
    // The server's process CPU reached both loads in its stats messages.
    assert!(a.server_cpu_s > 0.0 && b.server_cpu_s > 0.0, "{a:?}");
    Ok(())
}
