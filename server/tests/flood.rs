//! Admission under connection floods, over real QUIC on loopback against the
//! real binary run with connect tokens and 64 player slots: honest newcomers
//! (each from a loopback address of its own, as players are hosts of their
//! own) join within 2 s while one source floods the server with QUIC
//! Initials it never finishes, and while it floods it with full handshakes
//! that never say `Hello`; an unanswered Initial gets back less than three
//! times its size; a connection that never reaches `Welcome` is closed 5 s
//! after its first packet, whichever phase it stalls in. Every flood is
//! bounded in count and time.

mod support;

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use quiver_client::core::ClientOptions;
use quiver_client::net::{CertPin, ConnectOptions, Connection, connection::udp_socket, verify};
use quiver_protocol::ALPN;
use quiver_tests::flood::{self, Flood, FloodReport};
use quiver_tests::scratch_dir;
use support::{ServerProcess, issue_token, welcome, write_secret};

/// Newcomers per flood, and how many must be in within [`JOIN_WITHIN`].
const NEWCOMERS: usize = 16;
const MUST_JOIN: usize = 15;
const JOIN_WITHIN: Duration = Duration::from_secs(2);

fn loopback(a: u8, b: u8, c: u8) -> IpAddr {
    IpAddr::V4(Ipv4Addr::new(127, a, b, c))
}

/// One honest player from `from`: the time from its first packet to `Welcome`.
async fn newcomer(
    server: SocketAddr,
    pin: CertPin,
    from: IpAddr,
    token: String,
) -> anyhow::Result<Duration> {
    let socket = udp_socket(SocketAddr::new(from, 0))?;
    let endpoint = quinn::Endpoint::new(
        quinn::EndpointConfig::default(),
        None,
        socket,
        Arc::new(quinn::TokioRuntime),
    )?;
    let started = Instant::now();
    let mut options = ConnectOptions::new(server, pin, "newcomer");
    options.token = Some(token);
    let mut conn = Connection::connect_on(endpoint, options, ClientOptions::default()).await?;
    welcome(&mut conn).await?;
    let took = started.elapsed();
    conn.leave().await;
    Ok(took)
}

/// [`NEWCOMERS`] players joining at once, from `127.0.SUBNET.1` on; their
/// join times (`None`: refused or not in within 10 s).
async fn newcomers(
    server: &ServerProcess,
    secret: &str,
    subnet: u8,
) -> anyhow::Result<Vec<Option<Duration>>> {
    let mut joining = Vec::new();
    for i in 0..NEWCOMERS {
        let id = u64::from(subnet) * 100 + i as u64;
        let token = issue_token(secret, id, "newcomer", 300)?;
        let from = loopback(0, subnet, i as u8 + 1);
        joining.push(tokio::spawn(tokio::time::timeout(
            Duration::from_secs(10),
            newcomer(server.addr, server.pin()?, from, token),
        )));
    }
    let mut times = Vec::new();
    for join in joining {
        times.push(match join.await? {
            Ok(Ok(took)) => Some(took),
            Ok(Err(e)) => {
                println!("a newcomer failed: {e:#}");
                None
            }
            Err(_) => None,
        });
    }
    Ok(times)
}

/// Prints the join times and checks the target.
fn judge(flood: &str, times: &[Option<Duration>], report: &FloodReport) {
    let mut joined: Vec<Duration> = times.iter().flatten().copied().collect();
    joined.sort();
    let in_time = joined.iter().filter(|t| **t <= JOIN_WITHIN).count();
    let median = joined.get(joined.len() / 2).copied().unwrap_or_default();
    let worst = joined.last().copied().unwrap_or_default();
    println!(
        "{flood}: {in_time} of {NEWCOMERS} newcomers joined within {JOIN_WITHIN:?} \
         (median {median:?}, slowest {worst:?}); the flood: {report:?}, \
         amplification {:.3}",
        report.amplification()
    );
    assert!(
        in_time >= MUST_JOIN,
        "{flood}: only {in_time} of {NEWCOMERS} joined within {JOIN_WITHIN:?}: {times:?}"
    );
}

fn start_server(tag: &str) -> anyhow::Result<(quiver_tests::ScratchDir, ServerProcess, String)> {
    let dir = scratch_dir(tag);
    let secret = write_secret(&dir)?;
    let server = ServerProcess::start(
        &dir.join("data"),
        &["--auth-secret-file", &secret, "--max-clients", "64"],
    )?;
    Ok((dir, server, secret))
}

/// About 400 connection attempts a second for 5 s from one source.
fn flood_of_400_a_second(server: &ServerProcess, pin: CertPin) -> Flood {
    Flood {
        server: server.addr,
        from: loopback(0, 0, 2),
        pin,
        count: 2000,
        per_sec: 400,
        linger: Duration::from_secs(1),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn newcomers_join_within_2_s_under_an_initial_flood_and_a_handshake_flood()
-> anyhow::Result<()> {
    let (_dir, mut server, secret) = start_server("flood-newcomers")?;
    let pin = server.pin()?;
    // Initials never answered.
    let initials = flood_of_400_a_second(&server, pin.clone());
    let flooding = tokio::spawn(async move { flood::raw_initials(&initials).await });
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let times = newcomers(&server, &secret, 1).await?;
    let report = flooding.await??;
    judge("Initial flood", &times, &report);
    assert!(report.amplification() <= 3.0, "{report:?}");
    assert!(server.counter("quic_retries")? >= 2000);

    // The same rate of full handshakes that then say nothing.
    let handshakes = Flood {
        from: loopback(0, 0, 3),
        ..flood_of_400_a_second(&server, pin.clone())
    };
    let flooding = tokio::spawn(async move { flood::handshakes(&handshakes).await });
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let times = newcomers(&server, &secret, 2).await?;
    let report = flooding.await??;
    judge("handshake flood", &times, &report);
    let refused = server.counter("setup_refused_source")?;
    assert!(refused > 1000, "one source is held to its share: {refused}");
    assert!(server.counter("joins")? >= 2 * MUST_JOIN as u64);
    server.signal("TERM")?;
    assert!(server.wait_exit(Duration::from_secs(10))?.success());
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unanswered_initial_gets_back_less_than_three_times_its_size() -> anyhow::Result<()> {
    let (_dir, server, _secret) = start_server("flood-amplification")?;
    // Long enough for every retransmission a server could send before
    // giving up on the connection.
    let probe = Flood {
        server: server.addr,
        from: loopback(0, 0, 4),
        pin: server.pin()?,
        count: 1,
        per_sec: 1,
        linger: Duration::from_secs(7),
    };
    let report = flood::raw_initials(&probe).await?;
    println!(
        "one unanswered Initial: {} bytes sent, {} back in {} datagrams: {:.3}x",
        report.bytes_sent,
        report.bytes_back,
        report.datagrams_back,
        report.amplification()
    );
    assert!(report.bytes_sent >= 1200, "{report:?}");
    assert!(report.datagrams_back >= 1, "the Retry: {report:?}");
    assert!(report.amplification() <= 3.0, "{report:?}");
    Ok(())
}

/// A handshaken connection that opens its control stream (and says
/// nothing on it) after `stream_after`, or never; how long after its first
/// packet the server closed it.
async fn stalled(
    server: SocketAddr,
    pin: CertPin,
    from: IpAddr,
    stream_after: Option<Duration>,
) -> anyhow::Result<Duration> {
    let tls = verify::client_tls(pin, ALPN)?;
    let quic = quinn::crypto::rustls::QuicClientConfig::try_from(tls)?;
    let mut endpoint = quinn::Endpoint::client(SocketAddr::new(from, 0))?;
    endpoint.set_default_client_config(quinn::ClientConfig::new(Arc::new(quic)));
    let started = Instant::now();
    let conn = tokio::time::timeout(
        Duration::from_secs(10),
        endpoint.connect(server, "localhost")?,
    )
    .await??;
    let _stream = match stream_after {
        Some(after) => {
            tokio::time::sleep(after).await;
            let (mut send, recv) = conn.open_bi().await?;
            // A stream is only seen by the peer once something is sent on it.
            send.write_all(&[0, 0]).await?;
            Some((send, recv))
        }
        None => None,
    };
    tokio::time::timeout(Duration::from_secs(20), conn.closed())
        .await
        .context("never closed")?;
    Ok(started.elapsed())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_connection_that_never_reaches_welcome_is_closed_5_s_after_its_first_packet()
-> anyhow::Result<()> {
    let (_dir, server, _secret) = start_server("flood-deadline")?;
    let pin = server.pin()?;
    let (no_stream, late_stream) = tokio::join!(
        stalled(server.addr, pin.clone(), loopback(0, 0, 5), None),
        stalled(
            server.addr,
            pin.clone(),
            loopback(0, 0, 6),
            Some(Duration::from_secs(4))
        ),
    );
    let (no_stream, late_stream) = (no_stream?, late_stream?);
    println!("closed after: no stream {no_stream:?}, a stream at 4 s {late_stream:?}");
    for took in [no_stream, late_stream] {
        // The deadline is 5 s; the rest is slack for a loaded machine.
        assert!(
            took >= Duration::from_millis(4900) && took < Duration::from_millis(6500),
            "{took:?}"
        );
    }
    Ok(())
}
