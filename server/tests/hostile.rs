//! Hostile clients over real QUIC on loopback against the real binary run
//! with connect tokens: oversized and truncated datagrams, truncated control
//! messages, random bytes on the stream and in datagrams, a wrong protocol
//! version, orders for someone else's session, NaN inputs, a flood, forged,
//! expired and reused tokens. A well-behaved client keeps receiving snapshots
//! throughout, and the `status` counters show each rejection. Then the faults:
//! a client that vanishes (its packets cut), and one that reconnects with a
//! fresh token; bytes that are not commands on the operator's standard
//! input. Every loop and wait is bounded.

mod support;

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use quiver_client::core::ClientEvent;
use quiver_client::net::{CertPin, verify};
use quiver_protocol::control::{self, AdminCommand, ClientControl, ServerControl};
use quiver_protocol::datagram::{self, ClientDatagram, Input};
use quiver_protocol::framing::{self, FrameDecoder};
use quiver_protocol::{ALPN, MAX_CONTROL_FRAME, PROTOCOL_VERSION};
use quiver_tests::scratch_dir;
use support::{ServerProcess, issue_token, welcome, write_secret};

/// A floor to stand on.
const FLOOR_SCENE: &str = r#"
[world]
name = "floor"

[[particle]]
name = "anchor"
position = [0.0, 0.0, 0.0]
mass = 0.0

[[constraint]]
kind = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]
"#;

/// A QUIC connection with no client library: any bytes, any time.
struct Raw {
    _endpoint: quinn::Endpoint,
    conn: quinn::Connection,
    send: quinn::SendStream,
    recv: quinn::RecvStream,
}

impl Raw {
    async fn connect(addr: SocketAddr, pin: CertPin) -> anyhow::Result<Self> {
        let tls = verify::client_tls(pin, ALPN)?;
        let quic = quinn::crypto::rustls::QuicClientConfig::try_from(tls)?;
        let mut endpoint = quinn::Endpoint::client(SocketAddr::from(([127, 0, 0, 1], 0)))?;
        endpoint.set_default_client_config(quinn::ClientConfig::new(Arc::new(quic)));
        let conn = tokio::time::timeout(
            Duration::from_secs(10),
            endpoint.connect(addr, "localhost")?,
        )
        .await??;
        let (send, recv) = conn.open_bi().await?;
        Ok(Self {
            _endpoint: endpoint,
            conn,
            send,
            recv,
        })
    }

    async fn write(&mut self, bytes: &[u8]) -> anyhow::Result<()> {
        self.send.write_all(bytes).await?;
        Ok(())
    }

    async fn hello(
        &mut self,
        version: u32,
        name: &str,
        token: Option<String>,
    ) -> anyhow::Result<()> {
        let frame = control::encode_frame(&ClientControl::Hello {
            version,
            name: name.into(),
            token,
        })?;
        self.write(&frame).await
    }

    /// The server's control messages until `want` matches one, or the stream ends.
    async fn until(
        &mut self,
        timeout: Duration,
        want: impl Fn(&ServerControl) -> bool,
    ) -> anyhow::Result<ServerControl> {
        let end = tokio::time::Instant::now() + timeout;
        let mut decoder = FrameDecoder::new(MAX_CONTROL_FRAME);
        loop {
            while let Some(frame) = decoder.next_frame()? {
                let message = control::decode_server(&frame)?;
                if want(&message) {
                    return Ok(message);
                }
            }
            match tokio::time::timeout_at(end, self.recv.read_chunk(64 * 1024, true)).await {
                Err(_) => bail!("nothing wanted within {timeout:?}"),
                Ok(Ok(Some(chunk))) => decoder.push(&chunk.bytes),
                Ok(Ok(None)) => bail!("the stream ended"),
                Ok(Err(e)) => bail!("the stream failed: {e}"),
            }
        }
    }

    /// Waits for the `Kick` and returns its reason; if the connection is
    /// already closed, the reason the server closed it with (the same text).
    async fn kicked(&mut self) -> anyhow::Result<String> {
        let kick = self
            .until(Duration::from_secs(10), |m| {
                matches!(m, ServerControl::Kick { .. })
            })
            .await;
        match (kick, self.conn.close_reason()) {
            (Ok(ServerControl::Kick { reason }), _) => Ok(reason),
            (_, Some(quinn::ConnectionError::ApplicationClosed(close))) => {
                Ok(String::from_utf8_lossy(&close.reason).into_owned())
            }
            (other, close) => bail!("not kicked: {other:?}, {close:?}"),
        }
    }

    async fn welcomed(&mut self) -> anyhow::Result<()> {
        let message = self
            .until(Duration::from_secs(10), |m| {
                matches!(m, ServerControl::Welcome(_) | ServerControl::Kick { .. })
            })
            .await?;
        match message {
            ServerControl::Welcome(_) => Ok(()),
            other => bail!("not welcomed: {other:?}"),
        }
    }

    fn datagram(&self, bytes: Vec<u8>) -> anyhow::Result<()> {
        self.conn.send_datagram(bytes.into())?;
        Ok(())
    }
}

/// Deterministic noise (xorshift64*), so a failure can be replayed.
fn noise(seed: u64, len: usize) -> Vec<u8> {
    let mut x = seed.max(1);
    (0..len)
        .map(|_| {
            x ^= x >> 12;
            x ^= x << 25;
            x ^= x >> 27;
            (x.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 56) as u8
        })
        .collect()
}

fn input_datagram(sequence: u32, movement: [f32; 3]) -> anyhow::Result<Vec<u8>> {
    Ok(datagram::encode_client(&ClientDatagram::Input {
        inputs: vec![Input {
            sequence,
            tick: 1,
            movement,
            jump: false,
            grab: false,
        }],
        ack_snapshot_tick: 0,
    })?)
}

/// A well-behaved client in the background: it sends an input with every
/// complete snapshot and records when each arrived, until told to stop.
struct Honest {
    arrivals: Arc<Mutex<Vec<Instant>>>,
    stop: Arc<AtomicBool>,
    task: tokio::task::JoinHandle<anyhow::Result<()>>,
}

impl Honest {
    async fn join(server: &ServerProcess, token: String) -> anyhow::Result<Self> {
        let mut conn = server.connect("honest", Some(token)).await?;
        welcome(&mut conn).await?;
        let arrivals = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let (a, s) = (arrivals.clone(), stop.clone());
        let task = tokio::spawn(async move {
            while !s.load(Ordering::Relaxed) {
                match tokio::time::timeout(Duration::from_secs(2), conn.next_event()).await {
                    Err(_) => bail!("no event for 2 s"),
                    Ok(None) => bail!("closed: {:?}", conn.core().phase()),
                    Ok(Some(ClientEvent::Closed { reason })) => bail!("closed: {reason}"),
                    Ok(Some(ClientEvent::Snapshot {
                        tick,
                        complete: true,
                    })) => {
                        a.lock()
                            .map_err(|_| anyhow::anyhow!("poisoned"))?
                            .push(Instant::now());
                        conn.send_input(tick + 1, [0.0; 3], false, false)?;
                    }
                    Ok(Some(_)) => {}
                }
            }
            conn.leave().await;
            Ok(())
        });
        Ok(Self {
            arrivals,
            stop,
            task,
        })
    }

    /// Stops; returns the snapshot arrival times.
    async fn finish(self) -> anyhow::Result<Vec<Instant>> {
        self.stop.store(true, Ordering::Relaxed);
        tokio::time::timeout(Duration::from_secs(10), self.task).await???;
        let arrivals = self
            .arrivals
            .lock()
            .map_err(|_| anyhow::anyhow!("poisoned"))?;
        Ok(arrivals.clone())
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hostile_clients_are_refused_counted_and_never_starve_an_honest_one() -> anyhow::Result<()>
{
    let dir = scratch_dir("hostile");
    let scene = dir.join("floor.toml");
    std::fs::write(&scene, FLOOR_SCENE)?;
    let secret = write_secret(&dir)?;
    let scene = scene.to_str().context("UTF-8 path")?;
    let mut server = ServerProcess::start(
        &dir.join("data"),
        &[
            "--scene",
            scene,
            "--auth-secret-file",
            &secret,
            "--max-clients",
            "16",
        ],
    )?;
    let (addr, pin) = (server.addr, server.pin()?);
    let honest = Honest::join(&server, issue_token(&secret, 1, "honest", 300)?).await?;
    let began = Instant::now();

    // A valid session that then misbehaves in datagrams.
    let mut raw = Raw::connect(addr, pin.clone()).await?;
    raw.hello(
        PROTOCOL_VERSION,
        "noisy",
        Some(issue_token(&secret, 2, "noisy", 300)?),
    )
    .await?;
    raw.welcomed().await?;
    let oversized = vec![0x01u8; raw.conn.max_datagram_size().context("datagrams")?.min(1200)];
    raw.datagram(oversized)?;
    let truncated = input_datagram(1, [1.0, 0.0, 0.0])?;
    raw.datagram(truncated[..truncated.len() - 3].to_vec())?;
    raw.datagram(noise(7, 100))?;
    for (i, nan) in [
        [f32::NAN, 0.0, 0.0],
        [f32::INFINITY, 1.0, 0.0],
        [0.0, 0.0, -1e20],
    ]
    .into_iter()
    .enumerate()
    {
        raw.datagram(input_datagram(10 + i as u32, nan)?)?;
    }
    // Let the datagrams land before the stream message that ends the session.
    tokio::time::sleep(Duration::from_millis(300)).await;
    // Someone else's session: a kick order without the admin token.
    raw.write(&control::encode_frame(&ClientControl::Admin(
        AdminCommand::Kick {
            client: 1,
            reason: "mine".into(),
        },
    ))?)
    .await?;
    let reason = raw.kicked().await?;
    assert!(
        reason.contains("admin commands need an admin token"),
        "{reason}"
    );

    // Garbage datagrams until the server closes the connection.
    let mut raw = Raw::connect(addr, pin.clone()).await?;
    raw.hello(
        PROTOCOL_VERSION,
        "garbage",
        Some(issue_token(&secret, 3, "garbage", 300)?),
    )
    .await?;
    raw.welcomed().await?;
    for seed in 0..40 {
        if raw.datagram(noise(100 + seed, 60)).is_err() {
            break; // closed by the server
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let reason = raw.kicked().await?;
    assert!(
        reason.contains("malformed datagrams per second"),
        "{reason}"
    );

    // A flood of valid inputs.
    let mut raw = Raw::connect(addr, pin.clone()).await?;
    raw.hello(
        PROTOCOL_VERSION,
        "flood",
        Some(issue_token(&secret, 4, "flood", 300)?),
    )
    .await?;
    raw.welcomed().await?;
    for sequence in 1..=3000 {
        if raw.datagram(input_datagram(sequence, [0.0; 3])?).is_err() {
            break;
        }
        if sequence % 200 == 0 {
            tokio::task::yield_now().await;
        }
    }
    let reason = raw.kicked().await?;
    assert!(reason.contains("flooding"), "{reason}");

    // Stream abuse, each on a connection of its own.
    let mut raw = Raw::connect(addr, pin.clone()).await?;
    raw.write(&noise(42, 3000)).await?;
    let reason = raw.kicked().await?;
    assert!(
        reason.contains("bad control"),
        "random stream bytes: {reason}"
    );

    let mut raw = Raw::connect(addr, pin.clone()).await?;
    let hello = control::encode_frame(&ClientControl::Hello {
        version: PROTOCOL_VERSION,
        name: "cut".into(),
        token: None,
    })?;
    let payload = &hello[4..hello.len() - 2];
    raw.write(&framing::frame(payload)).await?;
    let reason = raw.kicked().await?;
    assert!(
        reason.contains("bad control message"),
        "truncated hello: {reason}"
    );

    let mut raw = Raw::connect(addr, pin.clone()).await?;
    raw.hello(PROTOCOL_VERSION + 1, "future", None).await?;
    let reason = raw.kicked().await?;
    assert!(reason.contains("protocol version"), "{reason}");

    // Tokens: none, forged, expired, reused, another's name.
    let mut refusals = Vec::new();
    let reused = issue_token(&secret, 5, "once", 300)?;
    let mut first = Raw::connect(addr, pin.clone()).await?;
    first
        .hello(PROTOCOL_VERSION, "once", Some(reused.clone()))
        .await?;
    first.welcomed().await?;
    let other_dir = dir.join("other");
    let other_secret = write_secret(&other_dir)?;
    std::fs::write(&other_secret, b"another secret, thirty-two bytes")?;
    let expired = {
        // A one-second token, used after it ran out.
        let token = issue_token(&secret, 6, "late", 1)?;
        tokio::time::sleep(Duration::from_millis(2100)).await;
        token
    };
    for (name, token) in [
        ("none", None),
        (
            "forged",
            Some(issue_token(&other_secret, 7, "forged", 300)?),
        ),
        ("late", Some(expired)),
        ("once", Some(reused)),
        ("eve", Some(issue_token(&secret, 8, "bob", 300)?)),
    ] {
        let mut raw = Raw::connect(addr, pin.clone()).await?;
        raw.hello(PROTOCOL_VERSION, name, token).await?;
        refusals.push(raw.kicked().await?);
    }
    let expect = [
        "needs a connect token",
        "signature is not valid",
        "expired",
        "already used",
        "not the connect token's name",
    ];
    for (reason, want) in refusals.iter().zip(expect) {
        assert!(reason.contains(want), "`{reason}` should say `{want}`");
    }

    // The honest client was served all along.
    let hostile_for = began.elapsed();
    let arrivals = honest.finish().await?;
    let served: Vec<&Instant> = arrivals.iter().filter(|t| **t >= began).collect();
    let largest_gap = served
        .windows(2)
        .map(|w| w[1].duration_since(*w[0]))
        .max()
        .unwrap_or_default();
    let expected = hostile_for.as_secs_f64() * 30.0;
    println!(
        "honest client: {} complete snapshots in {hostile_for:?} of attack (30/s: {expected:.0}), \
         largest gap {largest_gap:?}",
        served.len()
    );
    assert!(
        served.len() as f64 >= 0.7 * expected,
        "only {} snapshots",
        served.len()
    );
    assert!(
        largest_gap < Duration::from_millis(500),
        "a gap of {largest_gap:?}"
    );

    for (counter, at_least) in [
        ("datagrams_malformed", 3 + 8),
        ("inputs_invalid", 3),
        ("admin_refused", 1),
        ("garbage_kicks", 1),
        ("flood_kicks", 1),
        ("control_malformed", 2),
        ("tokens_missing", 1),
        ("tokens_invalid", 2),
        ("tokens_expired", 1),
        ("tokens_reused", 1),
    ] {
        let value = server.counter(counter)?;
        assert!(
            value >= at_least,
            "{counter} = {value}, expected at least {at_least}"
        );
    }
    assert_eq!(server.counter("refused")?, 1, "the wrong protocol version");
    server.signal("TERM")?;
    assert!(server.wait_exit(Duration::from_secs(10))?.success());
    Ok(())
}

/// Forwards UDP between a client and the server until cut: then the client
/// has vanished as far as the server can tell.
struct CutCable {
    addr: SocketAddr,
    cut: Arc<AtomicBool>,
    task: tokio::task::JoinHandle<()>,
}

impl CutCable {
    async fn new(server: SocketAddr) -> anyhow::Result<Self> {
        let socket = Arc::new(tokio::net::UdpSocket::bind("127.0.0.1:0").await?);
        let upstream = Arc::new(tokio::net::UdpSocket::bind("127.0.0.1:0").await?);
        upstream.connect(server).await?;
        let addr = socket.local_addr()?;
        let cut = Arc::new(AtomicBool::new(false));
        let (down, up, c) = (socket.clone(), upstream.clone(), cut.clone());
        let task = tokio::spawn(async move {
            let mut client: Option<SocketAddr> = None;
            let mut a = vec![0u8; 65_536];
            let mut b = vec![0u8; 65_536];
            loop {
                tokio::select! {
                    Ok((n, from)) = down.recv_from(&mut a) => {
                        client = Some(from);
                        if !c.load(Ordering::Relaxed) {
                            let _ = up.send(&a[..n]).await;
                        }
                    }
                    Ok(n) = up.recv(&mut b) => {
                        if let (Some(to), false) = (client, c.load(Ordering::Relaxed)) {
                            let _ = down.send_to(&b[..n], to).await;
                        }
                    }
                }
            }
        });
        Ok(Self { addr, cut, task })
    }
}

impl Drop for CutCable {
    fn drop(&mut self) {
        self.task.abort();
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_vanished_client_is_dropped_and_a_fresh_token_lets_it_back_in() -> anyhow::Result<()> {
    let dir = scratch_dir("hostile-faults");
    let scene = dir.join("floor.toml");
    std::fs::write(&scene, FLOOR_SCENE)?;
    let secret = write_secret(&dir)?;
    let scene = scene.to_str().context("UTF-8 path")?;
    let mut server = ServerProcess::start(
        &dir.join("data"),
        &["--scene", scene, "--auth-secret-file", &secret],
    )?;
    let cable = CutCable::new(server.addr).await?;
    let mut options =
        quiver_client::net::ConnectOptions::new(cable.addr, server.pin()?, "wanderer");
    options.token = Some(issue_token(&secret, 9, "wanderer", 300)?);
    let mut conn = tokio::time::timeout(
        Duration::from_secs(10),
        quiver_client::net::Connection::connect(options),
    )
    .await??;
    welcome(&mut conn).await?;
    assert_eq!(server.counter("joins")?, 1);

    // The cable is cut: no Bye, no close, nothing.
    cable.cut.store(true, Ordering::Relaxed);
    let deadline = Instant::now() + Duration::from_secs(20);
    while server.counter("timeouts")? == 0 {
        anyhow::ensure!(
            Instant::now() < deadline,
            "the vanished client was never dropped"
        );
        std::thread::sleep(Duration::from_millis(500));
    }
    drop(conn);

    // Back with a fresh token for the same client id (the old session is
    // gone, so the id is free again), directly this time.
    let mut back = server
        .connect("wanderer", Some(issue_token(&secret, 9, "wanderer", 300)?))
        .await?;
    welcome(&mut back).await?;
    assert_eq!(server.counter("joins")?, 2);
    assert_eq!(server.counter("client_id_in_use")?, 0);
    back.leave().await;
    server.signal("TERM")?;
    assert!(server.wait_exit(Duration::from_secs(10))?.success());
    Ok(())
}

#[test]
fn a_non_loopback_bind_without_a_secret_is_refused_before_binding() -> anyhow::Result<()> {
    let dir = scratch_dir("hostile-open-bind");
    let data = dir.join("data");
    let data = data.to_str().context("UTF-8 path")?;
    // Refused at start: nothing is bound, so no traffic leaves loopback.
    let (status, _, stderr) = support::run_server(&["--bind", "0.0.0.0:0", "--data-dir", data])?;
    assert!(!status.success());
    assert!(
        stderr.contains("0.0.0.0:0 is not a loopback address")
            && stderr.contains("--insecure-open"),
        "{stderr}"
    );
    Ok(())
}

#[test]
fn the_token_command_refuses_a_short_secret_and_a_bad_ttl() -> anyhow::Result<()> {
    let dir = scratch_dir("hostile-token-command");
    let short = dir.join("short");
    std::fs::write(&short, b"too short")?;
    let short = short.to_str().context("UTF-8 path")?;
    let (status, _, stderr) =
        support::run_server(&["token", "--secret-file", short, "--client-id", "1"])?;
    assert!(!status.success());
    assert!(stderr.contains("at least 32 are needed"), "{stderr}");
    let secret = write_secret(&dir)?;
    let (status, _, stderr) = support::run_server(&[
        "token",
        "--secret-file",
        &secret,
        "--client-id",
        "1",
        "--ttl",
        "0",
    ])?;
    assert!(!status.success());
    assert!(stderr.contains("--ttl 0 is not in 1..=86400"), "{stderr}");
    let a = issue_token(&secret, 1, "", 300)?;
    let b = issue_token(&secret, 1, "", 300)?;
    assert_ne!(a, b, "two tokens for the same claims differ (random nonce)");
    Ok(())
}

#[test]
fn operator_commands_survive_any_bytes_on_standard_input() -> anyhow::Result<()> {
    let dir = scratch_dir("hostile-stdin");
    let mut server = ServerProcess::start(&dir.join("data"), &[])?;
    server.input(b"\xff\xfe\x00 not text\n")?;
    server.input(&vec![b'k'; 100_000])?;
    server.input(b"\nstatus\n")?;
    let error = support::line_containing(&server.stderr, "not UTF-8", support::WAIT)?;
    assert!(error.contains("error:"), "{error}");
    support::line_containing(&server.stderr, "longer than 4096 bytes", support::WAIT)?;
    let status = support::line_starting(&server.stdout, "status:", support::WAIT)?;
    assert!(status.contains("tick "), "{status}");
    server.command("quit")?;
    assert!(server.wait_exit(Duration::from_secs(10))?.success());
    Ok(())
}
