//! The QUIC transport alone, at the load test's traffic: how many connections
//! this machine carries before a single byte of Quiver's own work.
//!
//! One process, two runtimes, as `quiver-server` and `quiver-client --threads
//! 1 load` run them: a server endpoint (multi-threaded runtime, the server's
//! TLS identity and [`server_transport`] at the default budget) and one client endpoint shared by N
//! connections (current-thread runtime, or `--client-threads N`,
//! [`client_transport`]). Every
//! connection sends an `--input-bytes` datagram `--input-hz` times a second;
//! the server sends every connection a `--snapshot-bytes` datagram
//! `--snapshot-hz` times a second, from one task, as the server's driver
//! does. No decoding, no physics, no prediction: the cheapest possible
//! client and server on this transport. After every connection is up it
//! counts for `--seconds` and prints what each side sent and received, the
//! process's CPU time per second of wall time, and that CPU split per side:
//! the server runtime's threads (named [`SERVER_THREADS`]) against the rest
//! (the client runtime, on the main thread or its own workers), each per
//! connection-second: the floors a bot and the server's per-player cost are
//! held against.
//!
//! The traffic is a load test's: `--like REPORT.json` takes the sizes and
//! rates of a `quiver-client load --report` run (its mean snapshot and
//! input datagrams, and how many a bot got and sent a second), so that a
//! bot's CPU is held against the transport carrying exactly what the bots
//! carried; without it, the defaults are a playground load's.
//!
//! ```sh
//! cargo run --release -p quiver-tests --example transport_ceiling -- --connections 400
//! cargo run --release -p quiver-tests --example transport_ceiling -- --connections 500 --like load-500.json
//! ```
//!
//! Loopback only; every loop is bounded by `--seconds`.

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use bytes::Bytes;
use quiver_client::net::connection::{ConnectOptions, client_endpoint, client_transport};
use quiver_client::net::verify::{self, CertPin};
use quiver_client::swarm::Report;
use quiver_protocol::ALPN;
use quiver_server::net::Identity;
use quiver_server::net::driver::server_transport;
use quiver_server::net::tls;

#[derive(Clone, Copy, Debug)]
struct Traffic {
    connections: usize,
    seconds: f64,
    snapshot_bytes: usize,
    snapshot_hz: f64,
    input_bytes: usize,
    input_hz: f64,
    server_threads: usize,
    /// 1: a current-thread runtime, as `quiver-client --threads 1`.
    client_threads: usize,
}

impl Default for Traffic {
    /// A load test's traffic per bot on playground (100 bots, inputs per
    /// snapshot): 300-byte snapshots at 30/s, 157-byte input datagrams at
    /// 30/s.
    fn default() -> Self {
        Self {
            connections: 200,
            seconds: 15.0,
            snapshot_bytes: 300,
            snapshot_hz: 30.0,
            input_bytes: 157,
            input_hz: 30.0,
            server_threads: 2,
            client_threads: 1,
        }
    }
}

fn parse_args() -> Result<Traffic> {
    let mut traffic = Traffic::default();
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let value = args
            .next()
            .with_context(|| format!("{flag} needs a value"))?;
        let number = |what: &str| -> Result<f64> {
            value
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v > 0.0)
                .with_context(|| format!("{what} `{value}` is not a positive number"))
        };
        match flag.as_str() {
            "--connections" => traffic.connections = number("--connections")? as usize,
            "--seconds" => traffic.seconds = number("--seconds")?.min(600.0),
            "--snapshot-bytes" => traffic.snapshot_bytes = number("--snapshot-bytes")? as usize,
            "--snapshot-hz" => traffic.snapshot_hz = number("--snapshot-hz")?,
            "--input-bytes" => traffic.input_bytes = number("--input-bytes")? as usize,
            "--input-hz" => traffic.input_hz = number("--input-hz")?,
            "--server-threads" => traffic.server_threads = number("--server-threads")? as usize,
            "--client-threads" => traffic.client_threads = number("--client-threads")? as usize,
            "--like" => traffic.like(&value)?,
            other => bail!("unknown flag {other}"),
        }
    }
    if traffic.connections > 5_000 {
        bail!("--connections {} is over 5000", traffic.connections);
    }
    Ok(traffic)
}

impl Traffic {
    /// The sizes and rates of the load test whose JSON report is at `path`.
    fn like(&mut self, path: &str) -> Result<()> {
        let text = std::fs::read_to_string(path).with_context(|| format!("--like {path}"))?;
        let report: Report =
            serde_json::from_str(&text).with_context(|| format!("--like {path}: not a report"))?;
        let bot_seconds = report.bot_seconds;
        if bot_seconds <= 0.0 || report.snapshot_datagrams == 0 || report.input_datagrams == 0 {
            bail!("--like {path}: the report has no bot-seconds or datagram counts");
        }
        self.snapshot_hz = report.snapshot_datagrams as f64 / bot_seconds;
        self.input_hz = report.input_datagrams as f64 / bot_seconds;
        self.snapshot_bytes =
            (report.snapshot_bytes_down_per_s / self.snapshot_hz).round() as usize;
        // The up bytes count the few control frames too: near enough.
        self.input_bytes = (report.bytes_up_per_s / self.input_hz).round() as usize;
        Ok(())
    }
}

/// Counts shared by the tasks of one side.
#[derive(Default)]
struct Counts {
    sent: AtomicU64,
    received: AtomicU64,
}

impl Counts {
    fn take(&self) -> (u64, u64) {
        (
            self.sent.swap(0, Ordering::Relaxed),
            self.received.swap(0, Ordering::Relaxed),
        )
    }
}

/// The server runtime's thread name, by which its CPU is told apart.
const SERVER_THREADS: &str = "ceiling-server";

/// User + system CPU seconds of one thread's `/proc` stat line (100 ticks
/// a second), with the thread's name.
fn thread_cpu(stat: &str) -> Option<(String, f64)> {
    let name = stat.split_once('(')?.1.rsplit_once(')')?.0.to_string();
    // Fields after the command's closing parenthesis; utime and stime are
    // the 14th and 15th fields of the whole line.
    let after = stat.rsplit(')').next()?;
    let fields: Vec<&str> = after.split_whitespace().collect();
    let ticks = |i: usize| fields.get(i).and_then(|f| f.parse::<f64>().ok());
    Some((name, (ticks(11)? + ticks(12)?) / 100.0))
}

/// CPU seconds so far: the whole process (as the load test and the server
/// read their own, [`quiver_flags::process::cpu_seconds`]), and its server
/// threads' (which only `/proc`'s per-thread lines tell apart).
fn cpu_seconds() -> Result<(f64, f64)> {
    let total = quiver_flags::process::cpu_seconds()
        .context("this platform does not say the process's CPU time")?;
    let mut server = 0.0;
    let tasks = std::fs::read_dir("/proc/self/task").context("reading /proc/self/task")?;
    for task in tasks.flatten() {
        if let Some((name, cpu)) = std::fs::read_to_string(task.path().join("stat"))
            .ok()
            .and_then(|s| thread_cpu(&s))
            && name == SERVER_THREADS
        {
            server += cpu;
        }
    }
    Ok((total, server))
}

/// The server side: accepts connections, counts their datagrams, and sends
/// every open connection a snapshot-sized datagram at the snapshot rate.
async fn serve(
    endpoint: quinn::Endpoint,
    traffic: Traffic,
    counts: Arc<Counts>,
    stop: Arc<AtomicBool>,
) {
    let connections: Arc<std::sync::Mutex<Vec<quinn::Connection>>> = Arc::default();
    let accepting = {
        let connections = connections.clone();
        let counts = counts.clone();
        let endpoint = endpoint.clone();
        tokio::spawn(async move {
            while let Some(incoming) = endpoint.accept().await {
                let connections = connections.clone();
                let counts = counts.clone();
                tokio::spawn(async move {
                    let Ok(connection) = incoming.await else {
                        return;
                    };
                    if let Ok(mut list) = connections.lock() {
                        list.push(connection.clone());
                    }
                    while connection.read_datagram().await.is_ok() {
                        counts.received.fetch_add(1, Ordering::Relaxed);
                    }
                });
            }
        })
    };
    let payload = Bytes::from(vec![0x5a; traffic.snapshot_bytes]);
    let mut ticker = tokio::time::interval(Duration::from_secs_f64(1.0 / traffic.snapshot_hz));
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Burst);
    while !stop.load(Ordering::Relaxed) {
        ticker.tick().await;
        let list = connections.lock().map(|l| l.clone()).unwrap_or_default();
        for connection in &list {
            if connection.send_datagram(payload.clone()).is_ok() {
                counts.sent.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
    accepting.abort();
    endpoint.close(0u32.into(), b"done");
}

/// One client connection: an input datagram at the input rate, counting
/// what arrives, until `stop`.
async fn play(
    connection: quinn::Connection,
    traffic: Traffic,
    counts: Arc<Counts>,
    stop: Arc<AtomicBool>,
) {
    let payload = Bytes::from(vec![0xa5; traffic.input_bytes]);
    let mut ticker = tokio::time::interval(Duration::from_secs_f64(1.0 / traffic.input_hz));
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Burst);
    while !stop.load(Ordering::Relaxed) {
        tokio::select! {
            _ = ticker.tick() => {
                if connection.send_datagram(payload.clone()).is_ok() {
                    counts.sent.fetch_add(1, Ordering::Relaxed);
                }
            }
            datagram = connection.read_datagram() => match datagram {
                Ok(_) => {
                    counts.received.fetch_add(1, Ordering::Relaxed);
                }
                Err(_) => break,
            },
        }
    }
    connection.close(0u32.into(), b"done");
}

fn main() -> Result<()> {
    let traffic = parse_args()?;
    // The identity's directory, removed when `data_dir` is dropped.
    let data_dir = quiver_tests::scratch_dir("ceiling");
    let identity = Identity::load_or_create(&data_dir)?;
    let pin = CertPin::from_hex(&quiver_protocol::fingerprint::to_hex(
        &identity.fingerprint(),
    ))?;
    let server_runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(traffic.server_threads.max(1))
        .thread_name(SERVER_THREADS)
        .enable_all()
        .build()?;
    let client_runtime = match traffic.client_threads {
        0 | 1 => tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()?,
        n => tokio::runtime::Builder::new_multi_thread()
            .worker_threads(n)
            .enable_all()
            .build()?,
    };
    let server_counts = Arc::new(Counts::default());
    let client_counts = Arc::new(Counts::default());
    let stop = Arc::new(AtomicBool::new(false));

    let endpoint = {
        let _guard = server_runtime.enter();
        let kbps = quiver_server::core::ServerConfig::default().client_kbps;
        let config = tls::server_config(&identity, server_transport(kbps))?;
        let socket =
            quiver_client::net::connection::udp_socket(SocketAddr::from(([127, 0, 0, 1], 0)))?;
        quinn::Endpoint::new(
            quinn::EndpointConfig::default(),
            Some(config),
            socket,
            Arc::new(quinn::TokioRuntime),
        )?
    };
    let addr = endpoint.local_addr()?;
    let server = server_runtime.spawn(serve(
        endpoint,
        traffic,
        server_counts.clone(),
        stop.clone(),
    ));

    client_runtime.block_on(async {
        let client = client_endpoint(addr)?;
        let options = ConnectOptions::new(addr, pin.clone(), "ceiling");
        let tls = verify::client_tls(pin, ALPN)?;
        let quic = quinn::crypto::rustls::QuicClientConfig::try_from(tls)?;
        let mut config = quinn::ClientConfig::new(Arc::new(quic));
        config.transport_config(Arc::new(client_transport(&options)?));
        // Connect at 100 a second, as the load test ramps.
        let mut players = Vec::new();
        let mut ramp = tokio::time::interval(Duration::from_millis(10));
        for _ in 0..traffic.connections {
            ramp.tick().await;
            let connection = client.connect_with(config.clone(), addr, "localhost")?.await?;
            players.push(tokio::spawn(play(
                connection,
                traffic,
                client_counts.clone(),
                stop.clone(),
            )));
        }
        // Settle, then count.
        tokio::time::sleep(Duration::from_secs(2)).await;
        server_counts.take();
        client_counts.take();
        let (cpu_before, start) = (cpu_seconds()?, Instant::now());
        tokio::time::sleep(Duration::from_secs_f64(traffic.seconds)).await;
        let (cpu_after, wall) = (cpu_seconds()?, start.elapsed().as_secs_f64());
        let (down_sent, up_received) = server_counts.take();
        let (up_sent, down_received) = client_counts.take();
        stop.store(true, Ordering::Relaxed);
        for player in players {
            let _ = tokio::time::timeout(Duration::from_secs(2), player).await;
        }
        client.wait_idle().await;
        let n = traffic.connections as f64;
        let cpu = (cpu_after.0 - cpu_before.0) / wall;
        let server_cpu = (cpu_after.1 - cpu_before.1) / wall;
        let due_down = n * traffic.snapshot_hz * wall;
        let due_up = n * traffic.input_hz * wall;
        println!(
            "traffic per connection: down {} B at {:.1}/s, up {} B at {:.1}/s",
            traffic.snapshot_bytes, traffic.snapshot_hz, traffic.input_bytes, traffic.input_hz
        );
        println!(
            "connections {} seconds {wall:.1}: down sent {down_sent} ({:.1}% of due) received {down_received} ({:.2}% of sent); up sent {up_sent} ({:.1}% of due) received {up_received} ({:.2}% of sent); cpu {cpu:.2} cores ({:.0} us per connection-second: server {:.0}, client {:.0})",
            traffic.connections,
            100.0 * down_sent as f64 / due_down,
            100.0 * down_received as f64 / down_sent.max(1) as f64,
            100.0 * up_sent as f64 / due_up,
            100.0 * up_received as f64 / up_sent.max(1) as f64,
            cpu * 1e6 / n,
            server_cpu * 1e6 / n,
            (cpu - server_cpu) * 1e6 / n,
        );
        anyhow::Ok(())
    })?;
    let _ = server_runtime.block_on(server);
    Ok(())
}
