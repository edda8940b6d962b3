//! Snapshot bandwidth of `cubes-901` (Glenn Fiedler's snapshot compression
//! scene): the server core and one client over the in-memory link, 60 ticks
//! and 60 snapshots per second for the first 20 s, 100 ms round trip, 0% and
//! 5% loss, without a budget (the codec's own cost) and with the default
//! 256 kbit/s one. Prints, per run, for the ticks while the cubes move (some
//! body faster than 0.1 m/s) and once they rest: snapshot kbit/s per client
//! (datagram payload bytes, before QUIC/UDP headers), bits per snapshot, and
//! the view error (the client's newest state of each body, from whichever
//! snapshot carried it, against the server's state at the same moment, largest
//! over the bodies, m; counted once the client holds every body, and when
//! that was); and how many complete snapshots differed from the server's
//! quantised state at their tick (always 0: decoding is exact).
//!
//! `cargo run --release -p quiver-tests --example cubes_bandwidth`

use std::collections::BTreeMap;
use std::time::Duration;

use quiver_client::core::ClientPhase;
use quiver_protocol::datagram::SnapshotBody;
use quiver_protocol::snapshot::quantize;
use quiver_scene::library;
use quiver_server::core::{ServerConfig, ServerCore, capture_snapshot};
use quiver_tests::harness::Harness;
use quiver_tests::link::LinkConfig;

const STEP: Duration = Duration::from_micros(16_667);
const SECONDS: f64 = 20.0;
const MOVING_SPEED: f64 = 0.1;

#[derive(Default)]
struct Phase {
    ticks: u64,
    snapshots: u64,
    bytes: u64,
    view_errors: Vec<f64>,
}

impl Phase {
    fn kbps(&self) -> f64 {
        self.bytes as f64 * 8.0 / (self.ticks as f64 * STEP.as_secs_f64()) / 1000.0
    }

    fn bits_per_snapshot(&self) -> f64 {
        self.bytes as f64 * 8.0 / self.snapshots.max(1) as f64
    }

    fn error(&mut self, q: f64) -> f64 {
        self.view_errors.sort_by(f64::total_cmp);
        let i = ((self.view_errors.len() as f64 - 1.0) * q).round() as usize;
        self.view_errors.get(i).copied().unwrap_or(f64::NAN)
    }
}

fn max_speed(state: &SnapshotBody) -> f64 {
    state
        .bodies
        .iter()
        .map(|b| quantize::velocity_from(b.velocity).length())
        .fold(0.0, f64::max)
}

/// Largest distance between the same body in two states (m); a body the
/// view lacks counts as infinitely far.
fn view_error(view: Option<&SnapshotBody>, server: &SnapshotBody) -> f64 {
    let Some(view) = view else {
        return f64::INFINITY;
    };
    if view.bodies.len() != server.bodies.len() {
        return f64::INFINITY;
    }
    view.bodies
        .iter()
        .zip(&server.bodies)
        .map(|(a, b)| {
            (quantize::position_from(a.position) - quantize::position_from(b.position)).length()
        })
        .fold(0.0, f64::max)
}

fn run(loss: f64, client_kbps: u32) -> anyhow::Result<()> {
    let source = library::builtin("cubes-901")
        .ok_or_else(|| anyhow::anyhow!("no cubes-901"))?
        .to_string();
    let world = library::load_scene("cubes-901")?.build()?;
    let config = ServerConfig {
        snapshot_hz: 60,
        adaptive_tick_rate: false,
        client_kbps,
        ..ServerConfig::default()
    };
    let mut h = Harness::new(ServerCore::new(config, source, world)?, 17);
    let link = LinkConfig {
        loss,
        ..LinkConfig::with_rtt(Duration::from_millis(100))
    };
    h.add_client("viewer", link);
    let mut states: BTreeMap<u64, SnapshotBody> = BTreeMap::new();
    let (mut moving, mut resting) = (Phase::default(), Phase::default());
    let mut mismatches = 0u64;
    let mut checked = 0u64;
    let mut knows_all: Option<Duration> = None;
    let end = Duration::from_secs_f64(SECONDS);
    while h.now < end {
        let tick = h.server.tick_count() + 1;
        if matches!(h.peers[0].core.phase(), ClientPhase::Playing) {
            h.peers[0].core.send_input(tick, [0.0; 3], false, false)?;
        }
        let before_bytes = h.peers[0].down.bytes_sent;
        let before_datagrams = h.server.counters().snapshot_datagrams;
        h.step(STEP);
        let state = capture_snapshot(h.server.world());
        let snapshots = h.peers[0].core.snapshots();
        // The client's newest state of every body, whichever snapshot had it
        // (under a budget a snapshot carries only the bodies chosen for it).
        let view = (snapshots.ack_tick() > 0).then(|| SnapshotBody {
            bodies: snapshots.latest_bodies(),
            particles: Vec::new(),
        });
        let phase = if max_speed(&state) > MOVING_SPEED {
            &mut moving
        } else {
            &mut resting
        };
        phase.ticks += 1;
        phase.bytes += h.peers[0].down.bytes_sent - before_bytes;
        phase.snapshots += u64::from(h.server.counters().snapshot_datagrams > before_datagrams);
        let error = view_error(view.as_ref(), &state);
        if error.is_finite() {
            phase.view_errors.push(error);
            knows_all.get_or_insert(h.now);
        }
        states.insert(h.server.tick_count(), state);
    }
    for s in h.peers[0]
        .core
        .snapshots()
        .iter()
        .filter(|s| s.is_complete())
    {
        checked += 1;
        let server = &states[&s.tick];
        let differs = s.bodies.values().any(|b| {
            server
                .bodies
                .binary_search_by_key(&b.id, |x| x.id)
                .map_or(true, |i| server.bodies[i] != *b)
        });
        mismatches += u64::from(differs);
    }
    let budget = if client_kbps == 0 {
        "none".to_string()
    } else {
        format!("{client_kbps} kbit/s")
    };
    for (name, phase) in [("moving", &mut moving), ("resting", &mut resting)] {
        let (p50, p99) = (phase.error(0.5), phase.error(0.99));
        println!(
            "| {:.0}% | {budget} | {name} | {:.1} s | {:.1} | {:.0} | {} | {:.4} | {:.4} |",
            loss * 100.0,
            phase.ticks as f64 * STEP.as_secs_f64(),
            phase.kbps(),
            phase.bits_per_snapshot(),
            phase.snapshots,
            p50,
            p99,
        );
    }
    println!(
        "|   |   | the client first held every body at {:.2} s; complete snapshots checked against the server: {checked}, differing: {mismatches}; parts refused: {} |",
        knows_all.map_or(f64::NAN, |t| t.as_secs_f64()),
        h.peers[0].core.snapshots().refused()
    );
    Ok(())
}

fn main() -> anyhow::Result<()> {
    println!(
        "| loss | budget | phase | time | kbit/s per client | bits per snapshot sent | snapshots sent | view error p50 (m) | view error p99 (m) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for client_kbps in [0, 256] {
        for loss in [0.0, 0.05] {
            run(loss, client_kbps)?;
        }
    }
    Ok(())
}
