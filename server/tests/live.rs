//! The live spectator feed (`/live` on `--http`) of the real `quiver-server`
//! over real WebSockets on loopback: the scene then frames at the rate asked
//! for; a spectator that stops reading loses frames (none queued) and is
//! closed, while the others and the players go on; bad input closed with a
//! reason; 100 spectators at once against `--max-spectators`, with the
//! players' snapshots measured with and without them. Every wait is bounded.

use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use futures_util::{SinkExt, StreamExt};
use quiver_client::bot::Behaviour;
use quiver_client::core::ClientOptions;
use quiver_client::swarm::{self, Live, Names, Report, SwarmConfig};
use quiver_server::net::live::{IN_FLIGHT, STALL};
use quiver_tests::scratch_dir;
use quiver_view::frame;
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::protocol::frame::coding::CloseCode;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};

mod support;

use support::{ServerProcess, WAIT, line_starting};

type Ws = WebSocketStream<MaybeTlsStream<TcpStream>>;

/// One test at a time: each runs a server, and the timings they check (a
/// pause shorter than the stall limit, the players' delivery) should not
/// depend on how many others share the machine's two cores.
static ONE_AT_A_TIME: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

fn start(name: &str, args: &[&str]) -> anyhow::Result<(ServerProcess, String)> {
    let data = scratch_dir(name);
    let mut all = vec!["--http", "127.0.0.1:0"];
    all.extend_from_slice(args);
    let server = ServerProcess::start(&data, &all)?;
    let http = line_starting(&server.stdout, "http:", WAIT)?;
    Ok((server, http))
}

async fn connect(http: &str) -> anyhow::Result<Ws> {
    let (ws, _) = tokio::time::timeout(
        WAIT,
        tokio_tungstenite::connect_async(format!("ws://{http}/live")),
    )
    .await
    .context("no WebSocket handshake in time")??;
    Ok(ws)
}

/// The next message, within `WAIT`.
async fn next(ws: &mut Ws) -> anyhow::Result<Message> {
    match tokio::time::timeout(WAIT, ws.next()).await {
        Ok(Some(message)) => Ok(message?),
        Ok(None) => bail!("the feed ended"),
        Err(_) => bail!("no message within {WAIT:?}"),
    }
}

/// Reads the first message (the scene) and checks it.
async fn hello(ws: &mut Ws) -> anyhow::Result<serde_json::Value> {
    let Message::Text(text) = next(ws).await? else {
        bail!("the first message is not the scene's text");
    };
    let hello: serde_json::Value = serde_json::from_str(&text)?;
    anyhow::ensure!(hello["type"] == "scene", "first message: {text}");
    Ok(hello)
}

/// The frames received over `span` (their sequence numbers), other
/// messages skipped.
async fn frames_for(ws: &mut Ws, span: Duration) -> anyhow::Result<Vec<u32>> {
    let end = tokio::time::Instant::now() + span;
    let mut sequences = Vec::new();
    loop {
        match tokio::time::timeout_at(end, ws.next()).await {
            Err(_) => return Ok(sequences),
            Ok(None) => bail!("the feed ended"),
            Ok(Some(message)) => {
                if let Message::Binary(bytes) = message? {
                    sequences.push(frame::decode(&bytes)?.sequence);
                }
            }
        }
    }
}

/// The close frame the server ends with after `send`ing `message`.
async fn closed_after(http: &str, message: Message) -> anyhow::Result<(CloseCode, String)> {
    let mut ws = connect(http).await?;
    hello(&mut ws).await?;
    ws.send(message).await?;
    loop {
        match next(&mut ws).await {
            Ok(Message::Close(Some(frame))) => return Ok((frame.code, frame.reason.to_string())),
            Ok(Message::Close(None)) => bail!("closed without a reason"),
            Ok(_) => {}
            Err(e) => bail!("no close frame: {e:#}"),
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn frames_come_at_the_rate_asked_and_never_faster_than_snapshots() -> anyhow::Result<()> {
    let _serial = ONE_AT_A_TIME.lock().await;
    let (_server, http) = start("live-rate", &["--snapshot-hz", "20"])?;
    let mut ws = connect(&http).await?;
    let hello = hello(&mut ws).await?;
    assert_eq!(hello["snapshot_hz"], 20);
    assert!(
        hello["scene"]["bodies"]
            .as_array()
            .is_some_and(|b| !b.is_empty())
    );

    let full = frames_for(&mut ws, Duration::from_secs(2)).await?;
    ws.send(Message::text(r#"{"rate": 4}"#)).await?;
    // Frames already on their way arrive first.
    frames_for(&mut ws, Duration::from_millis(300)).await?;
    let slow = frames_for(&mut ws, Duration::from_secs(2)).await?;
    // Never more than the snapshot rate (a frame of slack at each end), and
    // at 4 Hz at most 4 a second.
    assert!(
        full.len() <= 2 * 20 + 2,
        "{} frames in 2 s at 20 Hz",
        full.len()
    );
    assert!(
        slow.len() <= 2 * 4 + 2,
        "{} frames in 2 s at 4 Hz",
        slow.len()
    );
    assert!(
        !slow.is_empty() && full.len() > slow.len(),
        "{full:?} {slow:?}"
    );
    assert!(
        full.windows(2).all(|w| w[0] < w[1]),
        "out of order: {full:?}"
    );

    let (code, reason) = closed_after(&http, Message::text(r#"{"rate": 21}"#)).await?;
    assert_eq!(code, CloseCode::Policy);
    assert_eq!(reason, "rate 21 is not in 1..=20 (the snapshot rate)");
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_is_closed_with_what_was_wrong() -> anyhow::Result<()> {
    let _serial = ONE_AT_A_TIME.lock().await;
    let (mut server, http) = start("live-bad", &[])?;
    let (code, reason) = closed_after(&http, Message::text("\u{0}\u{7f}garbage{")).await?;
    assert_eq!(code, CloseCode::Policy);
    assert!(reason.starts_with("not JSON"), "{reason}");
    let (code, reason) = closed_after(&http, Message::text(r#"{"speed": 1}"#)).await?;
    assert_eq!(code, CloseCode::Policy);
    assert_eq!(reason, "unknown key `speed` (expected rate, follow)");
    let (code, reason) = closed_after(&http, Message::binary(vec![0xff; 64])).await?;
    assert_eq!(code, CloseCode::Unsupported);
    assert_eq!(reason, "the feed takes JSON text messages only");
    // Over the size limit: the WebSocket layer refuses it (close 1009).
    let huge = format!(r#"{{"rate": 1, "pad": "{}"}}"#, "x".repeat(64 * 1024));
    let mut ws = connect(&http).await?;
    hello(&mut ws).await?;
    ws.send(Message::text(huge)).await?;
    let end = Instant::now() + WAIT;
    loop {
        anyhow::ensure!(Instant::now() < end, "an oversized message was not refused");
        match tokio::time::timeout(WAIT, ws.next()).await {
            Ok(Some(Ok(Message::Close(_)))) | Ok(Some(Err(_))) | Ok(None) => break,
            Ok(Some(Ok(_))) => {}
            Err(_) => bail!("an oversized message was not refused"),
        }
    }
    // A plain HTTP request to /live is no WebSocket.
    let mut plain = TcpStream::connect(&http).await?;
    tokio::io::AsyncWriteExt::write_all(
        &mut plain,
        b"GET /live HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n",
    )
    .await?;
    let mut answer = Vec::new();
    tokio::time::timeout(
        WAIT,
        tokio::io::AsyncReadExt::read_to_end(&mut plain, &mut answer),
    )
    .await??;
    let answer = String::from_utf8_lossy(&answer);
    assert!(answer.starts_with("HTTP/1.1 4"), "{answer}");

    // The server took it all in its stride: still ticking, still feeding.
    assert_eq!(server.counter("spectator_bad_messages")?, 3);
    let mut ws = connect(&http).await?;
    hello(&mut ws).await?;
    assert!(
        !frames_for(&mut ws, Duration::from_secs(1))
            .await?
            .is_empty()
    );
    Ok(())
}

/// A WebSocket on a socket with a tiny receive buffer, so that a spectator
/// that stops reading stops the server's writes within a frame or two.
async fn connect_small_buffer(http: &str) -> anyhow::Result<Ws> {
    let addr: std::net::SocketAddr = http.parse()?;
    let socket = socket2::Socket::new(socket2::Domain::IPV4, socket2::Type::STREAM, None)?;
    socket.set_recv_buffer_size(4096)?;
    socket.connect(&addr.into())?;
    socket.set_nonblocking(true)?;
    let stream = MaybeTlsStream::Plain(TcpStream::from_std(std::net::TcpStream::from(socket))?);
    let (ws, _) = tokio::time::timeout(
        WAIT,
        tokio_tungstenite::client_async(format!("ws://{http}/live"), stream),
    )
    .await
    .context("no WebSocket handshake in time")??;
    Ok(ws)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_spectator_that_stops_reading_loses_frames_and_nobody_else_does() -> anyhow::Result<()> {
    let _serial = ONE_AT_A_TIME.lock().await;
    // The default scene: frames are held back by the unanswered pings, not
    // by full buffers, so their size does not matter.
    let (mut server, http) = start("live-slow", &[])?;
    let outcome = slow_spectator(&mut server, &http).await;
    if outcome.is_err() {
        for line in server.stderr.try_iter() {
            eprintln!("server: {line}");
        }
    }
    outcome
}

async fn slow_spectator(server: &mut ServerProcess, http: &str) -> anyhow::Result<()> {
    let mut reader = connect(http).await?;
    hello(&mut reader).await?;
    let mut sleeper = connect_small_buffer(http).await?;
    let Message::Text(_) = tokio::time::timeout(WAIT, sleeper.next())
        .await?
        .context("no scene")??
    else {
        bail!("no scene");
    };
    let before = frames_for(&mut sleeper, Duration::from_millis(500))
        .await
        .context("the sleeper, before its pause")?;
    assert!(!before.is_empty());

    // The sleeper reads nothing for 3 s; the reader goes on.
    let paused = Instant::now();
    let ticks_before = server.counter("ticks")?;
    let read = frames_for(&mut reader, Duration::from_secs(3))
        .await
        .context("the reader")?;
    let ticks_after = server.counter("ticks")?;
    let gaps = read.windows(2).filter(|w| w[1] != w[0] + 1).count();
    // (Loose bounds: other builds share the machine's two cores; the point
    // is that the tick and the reader go on.)
    assert!(
        read.len() >= 3,
        "the reader got {} frames in 3 s",
        read.len()
    );
    assert!(
        ticks_after > ticks_before + 5,
        "{ticks_before} → {ticks_after}"
    );

    // On waking, it gets the few frames in flight and then the newest: the
    // frames of the pause were dropped, not kept for it.
    let newest_at_pause_end = *read.last().context("frames read")?;
    let pause = paused.elapsed();
    assert!(
        pause < STALL,
        "the pause ran past the stall limit: {pause:?}"
    );
    let woke = frames_for(&mut sleeper, Duration::from_secs(1))
        .await
        .context("the sleeper, after its pause")?;
    let stale = woke.iter().filter(|&&s| s < newest_at_pause_end).count();
    assert!(
        stale <= IN_FLIGHT as usize + 1,
        "{stale} frames from before the end of the pause reached it: {woke:?}"
    );
    assert!(woke.iter().any(|&s| s >= newest_at_pause_end), "{woke:?}");
    let dropped = server.counter("spectator_frames_dropped")?;
    assert!(
        dropped as usize >= read.len() / 2,
        "{dropped} dropped while the reader got {}",
        read.len()
    );
    println!(
        "reader: {} frames in 3 s ({gaps} gaps); sleeper: {} before, a pause of {pause:?}, then {woke:?}; {dropped} dropped",
        read.len(),
        before.len(),
    );
    Ok(())
}

/// `bots` bots wandering for `seconds`, and their report.
fn bots(server: &ServerProcess, bots: usize, seconds: u64) -> anyhow::Result<Report> {
    let config = SwarmConfig {
        server: server.addr,
        pin: server.pin()?,
        bots,
        ramp_per_s: 0.0,
        duration: Duration::from_secs(seconds),
        behaviour: Behaviour::Wander,
        seed: 11,
        client: ClientOptions::default(),
        token: None,
        mint: None,
        names: Names::default(),
        first_index: 0,
    };
    let run = std::thread::spawn(move || -> anyhow::Result<Report> {
        let runtime = tokio::runtime::Runtime::new()?;
        let outcomes = runtime.block_on(swarm::run(config, Arc::new(Live::default())))?;
        Ok(Report::from_outcomes(&outcomes, seconds as f64))
    });
    run.join()
        .map_err(|_| anyhow::anyhow!("the swarm panicked"))?
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_hundred_spectators_at_once_meet_the_limit_and_players_do_not_notice()
-> anyhow::Result<()> {
    let _serial = ONE_AT_A_TIME.lock().await;
    let (mut server, http) = start("live-crowd", &["--max-clients", "16"])?;
    let alone = tokio::task::block_in_place(|| bots(&server, 4, 4))?;

    // 100 at once while 4 bots play.
    let attempts = (0..100).map(|_| {
        let http = http.clone();
        tokio::spawn(async move {
            match tokio_tungstenite::connect_async(format!("ws://{http}/live")).await {
                Ok((mut ws, _)) => {
                    let read = async {
                        hello(&mut ws).await?;
                        frames_for(&mut ws, Duration::from_secs(5)).await
                    };
                    Ok(Some(read.await?.len()))
                }
                Err(tokio_tungstenite::tungstenite::Error::Http(response)) => {
                    anyhow::ensure!(response.status() == 503, "{response:?}");
                    Ok(None)
                }
                Err(e) => Err(anyhow::Error::from(e)),
            }
        })
    });
    let attempts: Vec<_> = attempts.collect();
    let crowd = tokio::task::block_in_place(|| bots(&server, 4, 4))?;
    let mut admitted = Vec::new();
    let mut refused = 0;
    for attempt in attempts {
        match attempt.await?? {
            Some(frames) => admitted.push(frames),
            None => refused += 1,
        }
    }
    assert_eq!(admitted.len(), 8, "admitted {admitted:?}");
    assert_eq!(refused, 92);
    assert!(admitted.iter().all(|&frames| frames > 0), "{admitted:?}");
    assert_eq!(server.counter("spectators_refused")?, 92);
    assert_eq!(server.counter("spectators_admitted")?, 8);

    println!(
        "players alone: delivery {:.3}, snapshot interval p50 {:.1} ms p99 {:.1} ms; \
         with 100 spectators knocking: delivery {:.3}, p50 {:.1} ms p99 {:.1} ms; \
         spectators' frames in 5 s: {admitted:?}",
        alone.delivery,
        alone.snapshot_interval_ms.p50,
        alone.snapshot_interval_ms.p99,
        crowd.delivery,
        crowd.snapshot_interval_ms.p50,
        crowd.snapshot_interval_ms.p99,
    );
    assert_eq!(alone.connected, 4);
    assert_eq!(crowd.connected, 4);
    assert!(
        alone.delivery > 0.9 && crowd.delivery > 0.9,
        "{alone:?} {crowd:?}"
    );
    // Nor does the server fall behind its snapshot rate for them.
    assert!(
        alone.rate_kept > 0.9 && crowd.rate_kept > 0.9,
        "{alone:?} {crowd:?}"
    );
    Ok(())
}
