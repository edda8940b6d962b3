//! Bots and the load test's machinery over real QUIC on loopback, against the
//! real `quiver-server` binary: 50 bots for 10 s, and one client through a
//! lossy relay (smooth view, a 3 s blackout survived, a longer one reported).
//! Every wait is bounded; the server is killed when the test ends.

use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use quiver_client::bot::Behaviour;
use quiver_client::core::{
    ClientEvent, ClientOptions, Controls, PredictionScope, ReceivedSnapshot, Sampled,
};
use quiver_client::net::{ConnectOptions, Connection};
use quiver_client::swarm::{self, Live, Names, Report, SwarmConfig};
use quiver_tests::relay::{Impairment, Relay};
use quiver_tests::scratch_dir;

mod support;

use support::ServerProcess;

/// The real server on the default scene with room for `max_clients`.
fn start_server(data_dir: &std::path::Path, max_clients: usize) -> anyhow::Result<ServerProcess> {
    ServerProcess::start(data_dir, &["--max-clients", &max_clients.to_string()])
}

/// The two tests each load both cores (a server and many clients): one at a time.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn check_report_consistency(report: &Report) {
    let json = serde_json_value(report);
    for key in [
        "bots",
        "connected",
        "dropped",
        "snapshots_expected",
        "snapshots_received",
        "snapshot_interval_ms",
        "rtt_ms",
        "bytes_down_per_s",
        "bytes_up_per_s",
        "corrections",
        "server_tick_ms",
    ] {
        assert!(
            json.contains(&format!("\"{key}\"")),
            "report lacks `{key}`: {json}"
        );
    }
    assert!(
        report.snapshots_received <= report.snapshots_expected,
        "{report:?}"
    );
    for spread in [report.snapshot_interval_ms, report.rtt_ms] {
        assert!(
            spread.p50 <= spread.p99 && spread.p99 <= spread.max,
            "{spread:?}"
        );
    }
    assert!(
        report.server_tick_ms.p50 <= report.server_tick_ms.p99 + 1e-9,
        "{report:?}"
    );
    assert!(report.connected <= report.bots && report.dropped <= report.connected);
}

fn serde_json_value(report: &Report) -> String {
    // The CLI writes exactly this (serde_json, pretty).
    serde_json::to_string_pretty(report).expect("the report serialises")
}

/// Fifty wandering bots ramped at 100 a second, ten seconds each, as
/// `quiver-client bot` runs them by default.
fn fifty_bots(server: &ServerProcess) -> anyhow::Result<SwarmConfig> {
    Ok(SwarmConfig {
        server: server.addr,
        pin: server.pin()?,
        bots: 50,
        ramp_per_s: 100.0,
        duration: Duration::from_secs(10),
        behaviour: Behaviour::Wander,
        seed: 3,
        client: ClientOptions {
            prediction: Some(PredictionScope::Players),
            ..ClientOptions::default()
        },
        token: None,
        mint: None,
        names: Names::default(),
        first_index: 0,
    })
}

#[test]
fn fifty_bots_play_ten_seconds_and_get_their_snapshots() -> anyhow::Result<()> {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let data = scratch_dir("bots-50");
    let server = start_server(&data, 64)?;
    let runtime = tokio::runtime::Runtime::new()?;
    let config = fifty_bots(&server)?;
    let outcomes = runtime.block_on(swarm::run(config, Arc::new(Live::default())))?;
    let report = Report::from_outcomes(&outcomes, 10.0);
    println!("{}", report.table());
    assert_eq!(report.connected, 50, "{:?}", report.first_errors);
    assert_eq!(report.dropped, 0, "{:?}", report.first_errors);
    assert!(report.worst_client_delivery >= 0.95, "{report:?}");
    assert!(report.rate_kept >= 0.95, "{report:?}");
    // The link is clean: no prediction error stays above 10 cm (a push by
    // another player may show one briefly until the next snapshots).
    assert!(report.longest_error_run_s < 0.5, "{report:?}");
    assert!(
        report.server_tick_ms.p50 > 0.0,
        "the server's stats arrived"
    );
    check_report_consistency(&report);
    Ok(())
}

#[test]
fn a_swarm_started_all_at_once_is_paced_by_the_gate_not_refused() -> anyhow::Result<()> {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let data = scratch_dir("bots-at-once");
    let mut server = start_server(&data, 64)?;
    let runtime = tokio::runtime::Runtime::new()?;
    // Four times the gate's default per-source limit, every bot due at once,
    // from the one loopback address.
    let bots = 4 * swarm::SETTING_UP;
    let config = SwarmConfig {
        bots,
        ramp_per_s: 0.0,
        duration: Duration::from_secs(2),
        behaviour: Behaviour::Idle,
        client: ClientOptions {
            prediction: None,
            ..ClientOptions::default()
        },
        ..fifty_bots(&server)?
    };
    let outcomes = runtime.block_on(swarm::run(config, Arc::new(Live::default())))?;
    let report = Report::from_outcomes(&outcomes, 2.0);
    assert_eq!(report.connected, bots, "{:?}", report.first_errors);
    assert_eq!(server.counter("setup_refused_source")?, 0);
    assert_eq!(server.counter("joins")?, bots as u64);
    server.signal("TERM")?;
    assert!(server.wait_exit(Duration::from_secs(10))?.success());
    Ok(())
}

/// Plays one client until `until`, returning the jumps of the shown avatar
/// in each frame beyond its own motion (`|Δshown - v Δt|`) once it is
/// predicted, and how the shown samples were made.
async fn play(
    connection: &mut Connection,
    until: Instant,
) -> (Vec<f64>, Vec<Sampled>, Option<String>) {
    let mut frame = tokio::time::interval(Duration::from_millis(16));
    frame.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut last: Option<(Duration, quiver_physics::DVec3, quiver_physics::DVec3)> = None;
    let mut jumps = Vec::new();
    let mut samples = Vec::new();
    let controls = Controls {
        movement: [1.0, 0.0, 0.0],
        ..Controls::default()
    };
    loop {
        if Instant::now() >= until {
            return (jumps, samples, None);
        }
        tokio::select! {
            event = connection.next_event() => match event {
                Some(ClientEvent::Closed { reason }) => return (jumps, samples, Some(reason)),
                None => return (jumps, samples, Some("ended".into())),
                Some(_) => {}
            },
            _ = frame.tick() => {
                connection.update(controls);
                let now = connection.now();
                let shown = connection.core().avatar_view(now);
                if let Some(view) = shown.filter(|v| v.sampled == Sampled::Predicted) {
                    if let Some((then, position, velocity)) = last {
                        let dt = now.saturating_sub(then).as_secs_f64();
                        let moved = view.position - position;
                        let expected = (velocity + view.velocity) * 0.5 * dt;
                        jumps.push((moved - expected).length());
                    }
                    last = Some((now, view.position, view.velocity));
                }
                if let Some(view) = shown {
                    samples.push(view.sampled);
                }
                // The other bodies as a renderer reads them, too.
                let remote = connection.core().view(now);
                samples.extend(remote.particles.iter().map(|p| p.sampled));
            }
        }
    }
}

/// A snapshot's server time less its arrival time: a constant clock offset
/// less its delay, so one that waited in a queue is lower than the rest.
fn path_sample(s: &ReceivedSnapshot) -> f64 {
    s.server_time - s.received_at.as_secs_f64()
}

/// The ticks of the snapshots held that arrived at or after `since` more
/// than `by` seconds later than the `fastest` path sample.
fn late_arrivals(connection: &Connection, since: Duration, fastest: f64, by: f64) -> Vec<u64> {
    connection
        .core()
        .snapshots()
        .iter()
        .filter(|s| s.received_at >= since && fastest - path_sample(s) > by)
        .map(|s| s.tick)
        .collect()
}

/// Where the client's clocks stand against the snapshots it holds: what a
/// failed "live again" needs to be told apart (an offset too far ahead of
/// the arrivals, or arrivals that stopped).
fn clock_report(connection: &Connection) -> String {
    let core = connection.core();
    let now = connection.now();
    let arrivals: Vec<String> = core
        .snapshots()
        .iter()
        .rev()
        .take(8)
        .map(|s| {
            format!(
                "tick {} at server {:.3} s arrived {:.3} s",
                s.tick,
                s.server_time,
                s.received_at.as_secs_f64()
            )
        })
        .collect();
    format!(
        "now {:.3} s, render time {:?}, delay {:?}, jitter p95 {:?}, newest snapshots: {arrivals:#?}",
        now.as_secs_f64(),
        core.render_time(now),
        core.interpolation_delay(),
        core.time_sync().map(|t| t.jitter(0.95)),
    )
}

#[test]
fn through_a_lossy_relay_the_view_stays_smooth_and_a_blackout_is_survived_or_reported()
-> anyhow::Result<()> {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let data = scratch_dir("bots-relay");
    let server = start_server(&data, 8)?;
    let runtime = tokio::runtime::Runtime::new()?;
    runtime.block_on(async {
        let impairment = Impairment {
            loss: 0.05,
            delay: Duration::from_millis(30),
            jitter: Duration::from_millis(10),
        };
        let relay = Relay::start(server.addr, impairment, 11).await?;
        let mut options = ConnectOptions::new(relay.addr, server.pin()?, "through-relay");
        options.keep_alive = Duration::from_millis(500);
        // At 5% loss a handshake with a Retry can lose a flight three times,
        // and QUIC's probe timer backs off 1 s, 2 s, 4 s: past the default
        // 5 s. This part is about the view once connected, so the handshake
        // may take longer. QUIC ends a handshake that hears nothing for the
        // idle timeout too (15 s by default, which 1 + 2 + 4 + 8 s of probes
        // reach), so that is raised with it; the 3 s blackout below is far
        // inside either.
        options.handshake_timeout = Duration::from_secs(20);
        options.idle_timeout = Duration::from_secs(30);
        let mut connection = Connection::connect(options).await?;
        let (mut jumps, _, closed) =
            play(&mut connection, Instant::now() + Duration::from_secs(4)).await;
        assert_eq!(closed, None);
        // Corrections are blended and ticks are shown at frame times: the
        // shown avatar moves with its velocity. On this shared machine frames
        // stall now and then (a stalled frame's catch-up fades in), so the
        // bound is on the 95th percentile and on the worst frame.
        jumps.sort_by(f64::total_cmp);
        let p95 = jumps.get(jumps.len() * 95 / 100).copied().unwrap_or(0.0);
        let worst = jumps.last().copied().unwrap_or(0.0);
        println!(
            "frames {}: correction jump p95 {p95:.4} m, worst {worst:.4} m",
            jumps.len()
        );
        assert!(jumps.len() > 100, "{} predicted frames", jumps.len());
        // Seen here: p95 1.3 cm typically, up to 5.6 cm in a run under load.
        assert!(p95 < 0.08, "p95 jump {p95} m");
        assert!(worst < 0.5, "worst jump {worst} m");
        let before = connection.core().metrics().snapshots_received;
        let fastest = connection
            .core()
            .snapshots()
            .iter()
            .map(path_sample)
            .reduce(f64::max)
            .context("snapshots before the blackout")?;

        // A 3 s blackout: QUIC keeps the connection, the view holds, then resumes.
        relay.set_blackout(true);
        let (_, samples, closed) =
            play(&mut connection, Instant::now() + Duration::from_secs(3)).await;
        assert_eq!(closed, None, "a 3 s blackout must not end the session");
        assert!(
            samples.contains(&Sampled::Held),
            "remote bodies are held when snapshots stop"
        );
        relay.set_blackout(false);
        let restored_at = connection.now();
        // QUIC's probe timer backed off during the blackout: recovery can take
        // a few seconds. Wait for it, bounded.
        let restored = Instant::now();
        let mut late = std::collections::BTreeSet::new();
        while connection.core().metrics().snapshots_received < before + 30 {
            assert!(
                restored.elapsed() < Duration::from_secs(12),
                "snapshots did not resume within 12 s"
            );
            let (_, _, closed) =
                play(&mut connection, Instant::now() + Duration::from_millis(250)).await;
            assert_eq!(closed, None);
            late.extend(late_arrivals(&connection, restored_at, fastest, 0.25));
        }
        println!(
            "snapshots flowing again {:?} after the blackout, {} of them over 0.25 s late",
            restored.elapsed(),
            late.len()
        );
        // A client silent through the blackout is sent a probe every 8
        // snapshot periods (3.75 a second at 30 Hz), up to 12 of which wait
        // in its connection's queue for the link, and a queue that does not
        // empty (the slow start after it) is not added to after a quarter
        // second: not the 45 to 60 old snapshots a full rate queued ahead
        // of the current ones.
        assert!(
            late.len() <= 24,
            "{} snapshots over 0.25 s late after the blackout: {late:?}",
            late.len()
        );
        // The time sync and the delay settle on the new arrivals within a few seconds.
        let (_, samples, closed) =
            play(&mut connection, Instant::now() + Duration::from_secs(3)).await;
        assert_eq!(closed, None);
        let recent: Vec<Sampled> = samples.iter().rev().take(20).copied().collect();
        assert!(
            recent.iter().all(|s| *s != Sampled::Held),
            "the view is live again: {recent:?}\n{}",
            clock_report(&connection)
        );

        // A blackout past the client's idle timeout: a clear disconnect. This
        // relay loses nothing: the 2 s idle timeout also bounds the handshake,
        // and one lost Initial or Retry backs QUIC's probe off past it, which
        // is not what this part tests.
        drop(connection);
        let clean = Impairment {
            loss: 0.0,
            ..impairment
        };
        let relay = Relay::start(server.addr, clean, 12).await?;
        let mut options = ConnectOptions::new(relay.addr, server.pin()?, "short-timeout");
        options.idle_timeout = Duration::from_secs(2);
        let mut connection = Connection::connect(options).await?;
        let (_, _, closed) = play(&mut connection, Instant::now() + Duration::from_secs(2)).await;
        assert_eq!(closed, None);
        relay.set_blackout(true);
        let (_, _, closed) = play(&mut connection, Instant::now() + Duration::from_secs(8)).await;
        let reason = closed.context("a long blackout must end in a reported disconnect")?;
        assert!(
            reason.contains("timed out") || reason.contains("closed"),
            "{reason}"
        );
        anyhow::Ok(())
    })
}

#[test]
fn a_client_that_falls_behind_sheds_stale_snapshots_instead_of_queueing_them() -> anyhow::Result<()>
{
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let data = scratch_dir("bots-shed");
    let server = start_server(&data, 8)?;
    let runtime = tokio::runtime::Runtime::new()?;
    runtime.block_on(async {
        let options = ConnectOptions::new(server.addr, server.pin()?, "stalled");
        let mut connection = Connection::connect(options).await?;
        // Play until the snapshots flow.
        let started = Instant::now();
        while connection.core().metrics().snapshots_received < 10 {
            assert!(started.elapsed() < Duration::from_secs(10), "no snapshots");
            let _ = tokio::time::timeout(Duration::from_millis(20), connection.next_event()).await;
            connection.update(Controls::default());
        }
        // The client stops reading for 3 s while it still sends its inputs
        // (a frame loop far behind on what arrives): ~90 snapshots arrive
        // meanwhile. (A client silent as well is sent only probes, which
        // the lossy relay's blackout checks.)
        let stalled = Instant::now();
        while stalled.elapsed() < Duration::from_secs(3) {
            tokio::time::sleep(Duration::from_millis(33)).await;
            connection.update(Controls::default());
        }
        // What was kept is about a second's worth, read at once.
        let mut drained = 0;
        while let Ok(Some(_)) =
            tokio::time::timeout(Duration::from_millis(1), connection.next_event()).await
        {
            drained += 1;
            assert!(drained < 500, "events kept coming");
        }
        // Read once nothing waits: what arrived and was never read.
        let shed = connection.datagrams_shed();
        println!("shed {shed} datagrams during the stall, {drained} events kept");
        assert!(shed >= 40, "only {shed} shed");
        assert!(drained <= 80, "{drained} events were queued");
        // And the client carries on with fresh snapshots.
        let before = connection.core().metrics().snapshots_received;
        let resumed = Instant::now();
        while connection.core().metrics().snapshots_received < before + 20 {
            assert!(
                resumed.elapsed() < Duration::from_secs(5),
                "no fresh snapshots"
            );
            let _ = tokio::time::timeout(Duration::from_millis(20), connection.next_event()).await;
            connection.update(Controls::default());
        }
        connection.leave().await;
        anyhow::Ok(())
    })?;
    drop(server);
    Ok(())
}
