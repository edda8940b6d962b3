//! The HTTP endpoint (`--http`) of the real `quiver-server` over real HTTP
//! on loopback: health and readiness, `/metrics` scraped during a bot run
//! (the counters move and match the bots' report), the token, and the bad
//! input refused at start (a busy port, a non-loopback address on a
//! loopback-only server). Every wait is bounded.

use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use quiver_client::bot::Behaviour;
use quiver_client::core::{ClientOptions, PredictionScope};
use quiver_client::swarm::{self, Live, Names, Report, SwarmConfig};
use quiver_tests::scratch_dir;

mod support;

use support::{ServerProcess, WAIT, line_starting, run_server};

/// A client that hands back every status instead of failing on 4xx/5xx.
fn agent() -> ureq::Agent {
    ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs(5)))
        .build()
        .into()
}

/// `GET url` with an optional bearer token: the status and the body.
fn get(url: &str, token: Option<&str>) -> anyhow::Result<(u16, String)> {
    let mut request = agent().get(url);
    if let Some(token) = token {
        request = request.header("Authorization", &format!("Bearer {token}"));
    }
    let mut response = request.call().with_context(|| format!("GET {url}"))?;
    let status = response.status().as_u16();
    Ok((status, response.body_mut().read_to_string()?))
}

/// The server's HTTP base URL, from its `http:` line. The server says it
/// listens only after its first tick, so both probes answer 200 from here.
fn http_base(server: &ServerProcess) -> anyhow::Result<String> {
    Ok(format!(
        "http://{}",
        line_starting(&server.stdout, "http:", WAIT)?
    ))
}

/// The value of the sample `name` (with its labels, as written) in `text`.
fn sample(text: &str, name: &str) -> anyhow::Result<f64> {
    text.lines()
        .find_map(|line| line.strip_prefix(name)?.strip_prefix(' '))
        .with_context(|| format!("no sample {name} in\n{text}"))?
        .trim()
        .parse()
        .with_context(|| format!("sample {name}"))
}

fn scrape(base: &str) -> anyhow::Result<String> {
    let (status, text) = get(&format!("{base}/metrics"), None)?;
    anyhow::ensure!(status == 200, "/metrics answered {status}: {text}");
    Ok(text)
}

#[test]
fn metrics_follow_a_bot_run_and_match_its_report() -> anyhow::Result<()> {
    let data = scratch_dir("http-bots");
    let server = ServerProcess::start(&data, &["--http", "127.0.0.1:0", "--max-clients", "16"])?;
    let base = http_base(&server)?;
    assert_eq!(get(&format!("{base}/healthz"), None)?.0, 200);
    assert_eq!(get(&format!("{base}/readyz"), None)?.0, 200);
    let before = scrape(&base)?;
    assert_eq!(sample(&before, "quiver_joins_total")?, 0.0);

    let bots = 6;
    let config = SwarmConfig {
        server: server.addr,
        pin: server.pin()?,
        bots,
        ramp_per_s: 0.0,
        duration: Duration::from_secs(4),
        behaviour: Behaviour::Wander,
        seed: 5,
        client: ClientOptions {
            prediction: Some(PredictionScope::Players),
            ..ClientOptions::default()
        },
        token: None,
        mint: None,
        names: Names::default(),
        first_index: 0,
    };
    let run = std::thread::spawn(move || -> anyhow::Result<Report> {
        let runtime = tokio::runtime::Runtime::new()?;
        let outcomes = runtime.block_on(swarm::run(config, Arc::new(Live::default())))?;
        Ok(Report::from_outcomes(&outcomes, 4.0))
    });

    // During the run: every bot is a player, and ticks and snapshot bytes move.
    let end = Instant::now() + Duration::from_secs(10);
    let during = loop {
        let text = scrape(&base)?;
        if sample(&text, "quiver_players")? == bots as f64 {
            break text;
        }
        anyhow::ensure!(Instant::now() < end, "the bots never all played:\n{text}");
        std::thread::sleep(Duration::from_millis(100));
    };
    std::thread::sleep(Duration::from_millis(500));
    let later = scrape(&base)?;
    for name in ["quiver_ticks_total", "quiver_snapshot_bytes_total"] {
        assert!(
            sample(&later, name)? > sample(&during, name)?,
            "{name} did not move"
        );
    }
    let playing = "quiver_connections{state=\"playing\"}";
    assert_eq!(sample(&during, playing)?, bots as f64);
    // The bots' avatars move, so they count as awake; the scene's particles
    // are counted too, awake or asleep.
    let awake = sample(&during, "quiver_particles{state=\"awake\"}")?;
    let asleep = sample(&during, "quiver_particles{state=\"asleep\"}")?;
    assert!(
        awake >= bots as f64 && awake + asleep > bots as f64,
        "{awake} awake, {asleep} asleep"
    );

    let report = run
        .join()
        .map_err(|_| anyhow::anyhow!("the swarm panicked"))??;
    assert_eq!(report.connected, bots, "{:?}", report.first_errors);
    // After the run: each bot joined once and left once, and the server sent
    // at least what the bots received.
    let end = Instant::now() + Duration::from_secs(5);
    let after = loop {
        let text = scrape(&base)?;
        if sample(&text, "quiver_players")? == 0.0 {
            break text;
        }
        anyhow::ensure!(Instant::now() < end, "the bots never left:\n{text}");
        std::thread::sleep(Duration::from_millis(100));
    };
    assert_eq!(sample(&after, "quiver_joins_total")?, bots as f64);
    assert_eq!(sample(&after, "quiver_leaves_total")?, bots as f64);
    let received = report.snapshot_bytes_down_per_s * report.duration_s * bots as f64;
    let sent = sample(&after, "quiver_snapshot_bytes_total")?;
    assert!(
        sent >= received * 0.9 && sent <= received * 1.5,
        "the server sent {sent} snapshot bytes, the bots report {received}"
    );
    let datagrams = sample(&after, "quiver_snapshot_datagrams_sent_total")?;
    assert!(datagrams >= report.snapshots_received as f64, "{report:?}");
    // On loopback a connection's queue empties between snapshots: a
    // datagram is held back only when a connection's task did not run for
    // a quarter second.
    let backlogged = sample(&after, "quiver_snapshot_datagrams_backlogged_total")?;
    assert!(
        backlogged <= datagrams * 0.01,
        "{backlogged} held back of {datagrams}"
    );
    assert!(sample(&after, "process_cpu_seconds_total")? > 0.0);
    assert!(sample(&after, "quiver_tick_duration_seconds_count")? > 0.0);
    Ok(())
}

#[test]
fn a_token_guards_every_route_but_the_probes() -> anyhow::Result<()> {
    let data = scratch_dir("http-token");
    let token_file = data.join("http-token");
    let token = "a token of twenty-four b";
    std::fs::write(&token_file, token)?;
    let token_path = token_file.to_str().context("UTF-8 path")?;
    let server = ServerProcess::start(
        &data,
        &["--http", "127.0.0.1:0", "--http-token-file", token_path],
    )?;
    let base = http_base(&server)?;
    assert_eq!(get(&format!("{base}/healthz"), None)?.0, 200);
    assert_eq!(get(&format!("{base}/readyz"), None)?.0, 200);
    let (status, body) = get(&format!("{base}/metrics"), None)?;
    assert_eq!(status, 401, "{body}");
    assert!(body.contains("Bearer"), "{body}");
    assert_eq!(get(&format!("{base}/metrics"), Some("wrong token"))?.0, 401);
    let (status, body) = get(&format!("{base}/metrics"), Some(token))?;
    assert_eq!(status, 200);
    assert!(body.contains("quiver_ticks_total"), "{body}");
    Ok(())
}

#[test]
fn a_busy_http_port_is_an_error_at_start() -> anyhow::Result<()> {
    let data = scratch_dir("http-busy");
    let busy = std::net::TcpListener::bind("127.0.0.1:0")?;
    let addr = busy.local_addr()?.to_string();
    let dir = data.to_str().context("UTF-8 path")?;
    let started = Instant::now();
    let (status, stdout, stderr) =
        run_server(&["--bind", "127.0.0.1:0", "--data-dir", dir, "--http", &addr])?;
    assert!(!status.success());
    assert!(started.elapsed() < WAIT);
    assert!(!stdout.contains("listening:"), "{stdout}");
    let expected = format!("cannot serve HTTP on {addr}: Address already in use");
    assert!(stderr.contains(&expected), "{stderr}");
    assert_eq!(stderr.matches("already in use").count(), 1, "{stderr}");
    Ok(())
}

#[test]
fn open_http_on_a_loopback_server_needs_a_token() -> anyhow::Result<()> {
    let data = scratch_dir("http-open");
    let dir = data.to_str().context("UTF-8 path")?;
    let (status, _, stderr) = run_server(&[
        "--bind",
        "127.0.0.1:0",
        "--data-dir",
        dir,
        "--http",
        "0.0.0.0:0",
    ])?;
    assert!(!status.success());
    assert!(
        stderr.contains("--http 0.0.0.0:0 is not a loopback address")
            && stderr.contains("--http-token-file"),
        "{stderr}"
    );
    Ok(())
}
