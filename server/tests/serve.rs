//! `quiver-server` (serve) as a real process over real QUIC on loopback: the
//! fingerprint flow, the snapshot rate, a tick-rate change from standard
//! input, SIGTERM, and clients refused for a wrong fingerprint or ALPN.
//! Every wait is bounded; the server process is killed if a test fails.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use anyhow::{Context, bail};
use quiver_client::core::ClientEvent;
use quiver_client::net::{CertPin, ConnectOptions, Connection};
use quiver_protocol::snapshot::quantize;
use quiver_tests::scratch_dir;

/// Nothing to stand on: an avatar falls freely, so its velocity is -g t.
const FALLING_SCENE: &str = r#"
[world]
name = "void"
gravity = [0.0, -9.81, 0.0]
damping = 0.0

[[particle]]
name = "marker"
position = [50.0, 0.0, 50.0]
mass = 0.0
"#;

mod support;

use support::{ServerProcess, line_containing, line_starting};

/// The server these tests run: room for four players, plus `extra`.
fn start_server(data_dir: &Path, extra: &[&str]) -> anyhow::Result<ServerProcess> {
    let args: Vec<&str> = ["--max-clients", "4"]
        .iter()
        .chain(extra)
        .copied()
        .collect();
    ServerProcess::start(data_dir, &args)
}

fn write_scene(dir: &Path) -> anyhow::Result<String> {
    let path = dir.join("void.toml");
    std::fs::write(&path, FALLING_SCENE)?;
    Ok(path.to_str().context("UTF-8 path")?.to_string())
}

async fn connect(server: &ServerProcess, name: &str) -> anyhow::Result<Connection> {
    let options = ConnectOptions::new(server.addr, server.pin()?, name);
    Ok(tokio::time::timeout(Duration::from_secs(10), Connection::connect(options)).await??)
}

/// The next event matching `want`, within `timeout`.
async fn event_where(
    conn: &mut Connection,
    timeout: Duration,
    mut want: impl FnMut(&ClientEvent) -> bool,
) -> anyhow::Result<ClientEvent> {
    let end = tokio::time::Instant::now() + timeout;
    loop {
        match tokio::time::timeout_at(end, conn.next_event()).await {
            Err(_) => bail!("no such event within {timeout:?}"),
            Ok(None) => bail!("the connection closed first: {:?}", conn.core().phase()),
            Ok(Some(event)) if want(&event) => return Ok(event),
            Ok(Some(_)) => {}
        }
    }
}

async fn welcome(conn: &mut Connection) -> anyhow::Result<u32> {
    match event_where(conn, Duration::from_secs(10), |e| {
        matches!(e, ClientEvent::Welcome { .. })
    })
    .await?
    {
        ClientEvent::Welcome { avatar, .. } => Ok(avatar),
        _ => unreachable!(),
    }
}

/// Complete snapshots received in `window`, sending an idle input with each.
async fn count_snapshots(conn: &mut Connection, window: Duration) -> anyhow::Result<usize> {
    let end = tokio::time::Instant::now() + window;
    let mut ticks = std::collections::BTreeSet::new();
    loop {
        match tokio::time::timeout_at(end, conn.next_event()).await {
            Err(_) => return Ok(ticks.len()),
            Ok(None) => bail!("closed while counting"),
            Ok(Some(ClientEvent::Snapshot {
                tick,
                complete: true,
            })) => {
                ticks.insert(tick);
                conn.send_input(tick + 1, [0.0; 3], false, false)?;
            }
            Ok(Some(_)) => {}
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_pinning_the_fingerprint_joins_and_snapshots_arrive_at_the_configured_rate()
-> anyhow::Result<()> {
    let dir = scratch_dir("serve-rate");
    let scene = write_scene(&dir)?;
    let server = start_server(
        &dir.join("data"),
        &["--scene", &scene, "--snapshot-hz", "30"],
    )?;
    assert_eq!(server.fingerprint.len(), 64, "{}", server.fingerprint);
    let mut conn = connect(&server, "counter").await?;
    welcome(&mut conn).await?;
    let welcome = conn.core().welcome().context("welcome kept")?;
    assert_eq!((welcome.tick_hz, welcome.snapshot_hz), (60, 30));
    // Let the first snapshots settle, then count over two seconds.
    count_snapshots(&mut conn, Duration::from_millis(300)).await?;
    let window = Duration::from_secs(2);
    let got = count_snapshots(&mut conn, window).await?;
    let rate = got as f64 / window.as_secs_f64();
    println!("snapshot rate over loopback: {rate:.1}/s (configured 30)");
    assert!(
        (rate - 30.0).abs() <= 0.15 * 30.0,
        "{got} snapshots in {window:?}"
    );
    conn.leave().await;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_tick_rate_change_from_stdin_is_announced_velocity_stays_continuous_and_sigterm_says_bye()
-> anyhow::Result<()> {
    let dir = scratch_dir("serve-tick-rate");
    let scene = write_scene(&dir)?;
    let mut server = start_server(&dir.join("data"), &["--scene", &scene])?;
    let mut conn = connect(&server, "faller").await?;
    let avatar = welcome(&mut conn).await?;

    // A bad line is refused and changes nothing.
    server.command("tick-rate fast")?;
    let error = line_starting(&server.stderr, "error:", Duration::from_secs(5))?;
    assert!(
        error.contains("`fast` is not a whole number of Hz"),
        "{error}"
    );

    let mut fall: Vec<(u64, f64, f64)> = Vec::new(); // (tick, server time, vy)
    let mut change = None;
    let started = tokio::time::Instant::now();
    let mut sent = false;
    while started.elapsed() < Duration::from_secs(3) {
        if !sent && started.elapsed() > Duration::from_millis(1200) {
            server.command("tick-rate 30")?;
            sent = true;
        }
        let event = tokio::time::timeout(Duration::from_secs(2), conn.next_event())
            .await
            .context("events keep coming")?
            .context("still connected")?;
        match event {
            ClientEvent::TickRate { tick_hz, tick, .. } => change = Some((tick_hz, tick)),
            ClientEvent::Snapshot {
                tick,
                complete: true,
            } => {
                let snapshot = conn.core().snapshots().get(tick).context("kept")?;
                if let Some(p) = snapshot.particles.get(&avatar) {
                    let v = quantize::velocity_from(p.velocity);
                    fall.push((tick, snapshot.server_time, v.y));
                }
                conn.send_input(tick + 1, [0.0; 3], false, false)?;
            }
            _ => {}
        }
    }
    let (hz, at) = change.context("the tick-rate change was announced")?;
    assert_eq!(hz, 30);
    assert_eq!(conn.core().tick_hz(), 30);
    assert!(line_starting(&server.stdout, "ok: tick rate 30", Duration::from_secs(2)).is_ok());
    fall.sort_by_key(|s| s.0);
    let before = fall.iter().filter(|s| s.0 <= at).count();
    let after = fall.len() - before;
    assert!(
        before >= 10 && after >= 10,
        "{before} snapshots before, {after} after"
    );
    // Free fall: every interval's acceleration is -g, across the change too
    // (without the dt-change correction the velocity would jump by half).
    // A snapshot's velocity is the mean over the tick before it, the
    // velocity half a tick earlier: each sample is dated there, at its own
    // tick's length (60 Hz up to the change, 30 Hz after).
    let dated = |tick: u64, time: f64| time - 0.5 / if tick <= at { 60.0 } else { 30.0 };
    for pair in fall.windows(2) {
        let ((t0, time0, v0), (t1, time1, v1)) = (pair[0], pair[1]);
        let acceleration = (v1 - v0) / (dated(t1, time1) - dated(t0, time0));
        assert!(
            (acceleration + 9.81).abs() < 0.6,
            "ticks {t0}..{t1} (change at {at}): v {v0:.4} -> {v1:.4} m/s, a = {acceleration:.3}"
        );
    }
    let (_, _, v_at) = fall[before - 1];
    let (_, _, v_next) = fall[before];
    println!("avatar vy across the change: {v_at:.4} -> {v_next:.4} m/s");

    server.signal("TERM")?;
    let closed = event_where(&mut conn, Duration::from_secs(5), |e| {
        matches!(e, ClientEvent::Closed { .. })
    })
    .await?;
    let ClientEvent::Closed { reason } = closed else {
        unreachable!()
    };
    assert!(
        reason.contains("server closed: server shutting down"),
        "{reason}"
    );
    let status = server.wait_exit(Duration::from_secs(10))?;
    assert!(status.success(), "exit status {status}");
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_wrong_fingerprint_or_alpn_is_refused_and_others_are_still_served() -> anyhow::Result<()>
{
    let dir = scratch_dir("serve-refuse");
    let mut server = start_server(&dir.join("data"), &[])?;

    let mut wrong = [0u8; 32];
    wrong[0] = 1;
    let options = ConnectOptions::new(server.addr, CertPin::Sha256(wrong), "impostor");
    let error = Connection::connect(options)
        .await
        .expect_err("wrong fingerprint");
    println!("wrong fingerprint: {error}");
    assert!(
        error.to_string().contains("fingerprint mismatch"),
        "{error}"
    );

    let mut options = ConnectOptions::new(server.addr, server.pin()?, "old client");
    options.alpn = b"quiver/0".to_vec();
    let error = Connection::connect(options).await.expect_err("wrong ALPN");
    println!("wrong ALPN: {error}");
    assert!(error.to_string().contains("protocol"), "{error}");

    // The pinned DER file works as well as the fingerprint.
    let pin = CertPin::from_der_file(Path::new(&server.cert_path))?;
    assert_eq!(pin.fingerprint(), server.pin()?.fingerprint());
    let options = ConnectOptions::new(server.addr, pin, "good");
    let mut conn = Connection::connect(options).await?;
    welcome(&mut conn).await?;
    assert!(server.child.try_wait()?.is_none(), "the server runs on");
    conn.leave().await;
    server.command("quit")?;
    assert!(server.wait_exit(Duration::from_secs(10))?.success());
    Ok(())
}

#[test]
fn the_identity_is_made_once_and_reused() -> anyhow::Result<()> {
    let dir = scratch_dir("serve-identity");
    let data = dir.join("data");
    let first = start_server(&data, &[])?.fingerprint.clone();
    let mut again = start_server(&data, &[])?;
    let second = again.fingerprint.clone();
    assert_eq!(first, second, "the same certificate on the second start");
    // Ctrl-C ends it cleanly.
    again.signal("INT")?;
    let status = again.wait_exit(Duration::from_secs(10))?;
    assert!(status.success(), "exit status after Ctrl-C: {status}");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(data.join("key.der"))?
            .permissions()
            .mode();
        assert_eq!(mode & 0o777, 0o600, "key.der is private: {mode:o}");
    }
    let der = std::fs::read(data.join("cert.der"))?;
    assert_eq!(
        quiver_protocol::fingerprint::to_hex(&quiver_protocol::fingerprint::of(&der)),
        first
    );
    Ok(())
}

#[test]
fn a_bad_config_file_names_the_file_the_key_and_why() -> anyhow::Result<()> {
    let dir = scratch_dir("serve-config");
    let path = dir.join("server.toml");
    for (text, expected) in [
        ("tick-hz = 0\n", "`tick-hz`: 0 is not in 1..=1000"),
        ("tickrate = 30\n", "unknown field `tickrate`"),
    ] {
        std::fs::write(&path, text)?;
        let output = Command::new(env!("CARGO_BIN_EXE_quiver-server"))
            .arg("--config")
            .arg(&path)
            .args(["--data-dir"])
            .arg(dir.join("data"))
            .stdin(Stdio::null())
            .output()?;
        assert!(!output.status.success());
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(stderr.contains("server.toml"), "{stderr}");
        assert!(stderr.contains(expected), "{stderr}");
    }
    // The file's settings are used, and a flag overrides the file.
    std::fs::write(&path, "tick-hz = 40\nsnapshot-hz = 10\n")?;
    let mut server = start_server(
        &dir.join("data"),
        &[
            "--config",
            path.to_str().context("UTF-8")?,
            "--snapshot-hz",
            "20",
        ],
    )?;
    let serving = line_containing(&server.stderr, "serving on", Duration::from_secs(5))?;
    assert!(serving.contains("tick_hz=40 snapshot_hz=20"), "{serving}");
    server.command("status")?;
    let status = line_starting(&server.stdout, "status:", Duration::from_secs(5))?;
    assert!(status.contains("at 40 Hz"), "{status}");
    server.command("quit")?;
    assert!(server.wait_exit(Duration::from_secs(10))?.success());
    Ok(())
}
