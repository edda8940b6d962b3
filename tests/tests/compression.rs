//! The bit-packed delta snapshots end to end: every library scene round-trips
//! bit for bit, a client decodes only against the exact baseline it holds, a
//! lost baseline falls back to a full snapshot, and over a lossy 100 ms link
//! the client's snapshots of `cubes-901` are the server's quantised state.

use std::collections::BTreeMap;
use std::time::Duration;

use quiver_client::core::{ClientPhase, SnapshotBuffer, SnapshotRefused};
use quiver_protocol::datagram::{EncodedSnapshot, ServerDatagram, SnapshotBody, decode_server};
use quiver_protocol::snapshot::quantize;
use quiver_scene::library;
use quiver_server::core::{ServerConfig, ServerCore, capture_snapshot};
use quiver_tests::harness::{Harness, MAX_DATAGRAM};
use quiver_tests::link::LinkConfig;

const STEP: Duration = Duration::from_micros(16_667);

fn round_trip(state: &SnapshotBody, baseline: Option<(u64, &SnapshotBody)>) -> SnapshotBody {
    let encoded = EncodedSnapshot::encode(9, 0.15, state, baseline, MAX_DATAGRAM).expect("encodes");
    let mut decoded = SnapshotBody::default();
    for part in 0..encoded.parts.len() {
        let bytes = encoded.datagram(part, 3).expect("a datagram");
        assert!(bytes.len() <= MAX_DATAGRAM);
        let ServerDatagram::Snapshot { header, payload } = decode_server(&bytes).expect("decodes");
        assert_eq!(header.baseline, baseline.map_or(0, |(t, _)| t));
        quiver_protocol::snapshot::codec::decode_part(
            &payload,
            baseline.map(|(_, b)| b),
            &mut decoded,
        )
        .expect("a part decodes");
    }
    decoded
}

#[test]
fn every_library_scene_round_trips_bit_for_bit_full_and_as_a_delta() {
    for name in library::names() {
        let mut world = library::load_scene(name)
            .and_then(|s| s.build())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let before = capture_snapshot(&world);
        for _ in 0..20 {
            world.step();
        }
        let after = capture_snapshot(&world);
        assert_eq!(round_trip(&before, None), before, "{name} in full");
        assert_eq!(round_trip(&after, None), after, "{name} in full, later");
        assert_eq!(
            round_trip(&after, Some((1, &before))),
            after,
            "{name} as a delta"
        );
    }
}

/// Two snapshots of a falling scene as datagrams: `first` in full at tick 10,
/// `second` at tick 20 as a delta against it.
fn falling_pair() -> (Vec<Vec<u8>>, Vec<Vec<u8>>, SnapshotBody) {
    let mut world = library::load_scene("cubes-901")
        .and_then(|s| s.build())
        .expect("cubes-901 builds");
    let first = capture_snapshot(&world);
    for _ in 0..10 {
        world.step();
    }
    let second = capture_snapshot(&world);
    let datagrams = |e: EncodedSnapshot| -> Vec<Vec<u8>> {
        (0..e.parts.len())
            .map(|p| e.datagram(p, 0).expect("a datagram"))
            .collect()
    };
    let full = EncodedSnapshot::encode(10, 0.0, &first, None, MAX_DATAGRAM).expect("encodes");
    let delta = EncodedSnapshot::encode(20, 0.1, &second, Some((10, &first)), MAX_DATAGRAM)
        .expect("encodes");
    (datagrams(full), datagrams(delta), second)
}

fn insert(buffer: &mut SnapshotBuffer, bytes: &[u8]) -> Result<bool, SnapshotRefused> {
    let ServerDatagram::Snapshot { header, payload } = decode_server(bytes).expect("decodes");
    buffer.try_insert(Duration::ZERO, header, &payload)
}

#[test]
fn a_delta_is_refused_unless_its_exact_baseline_is_held_complete() {
    let (full, delta, second) = falling_pair();
    assert!(full.len() > 1, "the test needs a multi-part baseline");
    // No baseline at all.
    let mut buffer = SnapshotBuffer::default();
    assert_eq!(
        insert(&mut buffer, &delta[0]),
        Err(SnapshotRefused::MissingBaseline(10))
    );
    // The baseline with a part lost: incomplete, so not a baseline (and not acked).
    for part in &full[1..] {
        insert(&mut buffer, part).expect("a full part");
    }
    assert_eq!(buffer.ack_tick(), 0);
    assert_eq!(
        insert(&mut buffer, &delta[0]),
        Err(SnapshotRefused::MissingBaseline(10))
    );
    // Complete: acked, and the delta decodes to the server's state exactly.
    assert_eq!(insert(&mut buffer, &full[0]), Ok(true));
    assert_eq!(buffer.ack_tick(), 10);
    for (i, part) in delta.iter().enumerate() {
        assert_eq!(insert(&mut buffer, part), Ok(i + 1 == delta.len()));
    }
    let got = buffer.get(20).expect("kept");
    assert_eq!(got.baseline, 10);
    assert_eq!(
        got.bodies.values().copied().collect::<Vec<_>>(),
        second.bodies
    );
    assert_eq!(buffer.ack_tick(), 20);
    // A repeated part is refused, not applied twice.
    assert_eq!(
        insert(&mut buffer, &delta[0]),
        Err(SnapshotRefused::Inconsistent(20))
    );
}

fn cubes_server(client_kbps: u32) -> ServerCore {
    budgeted_cubes(client_kbps, 0.0)
}

fn send_idle_inputs(h: &mut Harness) {
    let tick = h.server.tick_count() + 1;
    for peer in &mut h.peers {
        if matches!(peer.core.phase(), ClientPhase::Playing) {
            peer.core
                .send_input(tick, [0.0; 3], false, false)
                .expect("input encodes");
        }
    }
}

#[test]
fn a_client_whose_baseline_fell_out_of_the_ring_gets_a_full_snapshot() {
    // Without a budget (the whole world, shared encodings) and with one
    // (each client its own choice, deltas against what it acknowledged).
    for client_kbps in [0, 256] {
        baseline_falls_out_of_the_ring(client_kbps);
    }
}

fn baseline_falls_out_of_the_ring(client_kbps: u32) {
    let mut h = Harness::new(cubes_server(client_kbps), 8);
    let link = LinkConfig::with_rtt(Duration::from_millis(40));
    h.add_client("cut-off", link);
    h.run(Duration::from_secs(1), STEP, send_idle_inputs);
    let before = h.peers[0].core.snapshots().ack_tick();
    assert!(before > 0, "snapshots arrived");
    // Everything to the client is lost for longer than the ring lasts (32
    // snapshots at 60/s): its ack stays old.
    h.peers[0].down.set_config(LinkConfig { loss: 1.0, ..link });
    h.run(Duration::from_secs(1), STEP, send_idle_inputs);
    // Only what was already in flight (20 ms) arrived.
    let stale = h.peers[0].core.snapshots().ack_tick();
    assert!(stale <= before + 4, "acked {stale} after {before}");
    h.peers[0].down.set_config(link);
    let cut = h.server.tick_count();
    h.run(Duration::from_millis(500), STEP, send_idle_inputs);
    let snapshots = h.peers[0].core.snapshots();
    let after: Vec<_> = snapshots.iter().filter(|s| s.tick > cut).collect();
    let first = after.first().expect("snapshots again");
    assert_eq!(first.baseline, 0, "the first one after the cut is full");
    assert!(first.is_complete());
    assert!(
        after.iter().any(|s| s.baseline > cut && s.is_complete()),
        "then deltas against it"
    );
    assert!(snapshots.ack_tick() > cut);
}

#[test]
fn over_a_lossy_100_ms_link_the_client_holds_the_servers_quantised_cubes() {
    let mut h = Harness::new(cubes_server(256), 901);
    let link = LinkConfig {
        loss: 0.05,
        ..LinkConfig::with_rtt(Duration::from_millis(100))
    };
    h.add_client("viewer", link);
    // The server's quantised state and true body positions at every tick.
    let mut server_states: BTreeMap<u64, SnapshotBody> = BTreeMap::new();
    let mut worst_quantisation = 0.0f64;
    let (mut complete, mut deltas, mut checked_up_to) = (0, 0, 0u64);
    let end = Duration::from_secs(5);
    while h.now < end {
        send_idle_inputs(&mut h);
        h.step(STEP);
        let world = h.server.world();
        let state = capture_snapshot(world);
        for (b, id) in state.bodies.iter().zip(world.bodies().rigid_ids()) {
            let pose = world.body_pose(id).expect("a rigid body");
            let error = (quantize::position_from(b.position) - pose.position).length();
            worst_quantisation = worst_quantisation.max(error);
        }
        server_states.insert(h.server.tick_count(), state);
        // Every snapshot completed since the last step is the server's state
        // at its tick, exactly.
        let snapshots = h.peers[0].core.snapshots();
        let since = checked_up_to;
        for s in snapshots
            .iter()
            .filter(|s| s.is_complete() && s.tick > since)
        {
            // A snapshot carries the bodies the server chose for this client;
            // each one is the server's quantised state at that tick.
            let server = &server_states[&s.tick];
            for b in s.bodies.values() {
                let i = server
                    .bodies
                    .binary_search_by_key(&b.id, |x| x.id)
                    .expect("a body the server has");
                assert_eq!(*b, server.bodies[i], "body {} at tick {}", b.id, s.tick);
            }
            for p in s.particles.values() {
                let i = server
                    .particles
                    .binary_search_by_key(&p.index, |x| x.index)
                    .expect("a particle the server has");
                assert_eq!(
                    *p, server.particles[i],
                    "particle {} at tick {}",
                    p.index, s.tick
                );
            }
            complete += 1;
            deltas += usize::from(s.baseline != 0);
            checked_up_to = s.tick;
        }
    }
    let snapshots = h.peers[0].core.snapshots();
    // Quantisation: half a 1/1024 m step per axis.
    let half_step = quantize::POSITION_STEP / 2.0 * 3f64.sqrt();
    assert!(
        worst_quantisation <= half_step + 1e-9,
        "{worst_quantisation}"
    );
    assert!(complete >= 100, "{complete} complete snapshots checked");
    assert!(deltas >= complete / 2, "{deltas} of {complete} were deltas");
    // Once the cubes rest, the budget lets the view keep up: the newest
    // complete snapshot is at most a round trip and a few snapshots old...
    let newest = snapshots.ack_tick();
    assert!(
        h.server.tick_count() - newest <= 12,
        "the view lags {} ticks",
        h.server.tick_count() - newest
    );
    // ...and every body the client holds is where the server had it then,
    // within 1 cm (its newest state of each body, whichever snapshot had it).
    let server = &server_states[&newest];
    let view = snapshots.latest_bodies();
    assert_eq!(
        view.len(),
        server.bodies.len(),
        "the client knows every body"
    );
    let worst = view
        .iter()
        .zip(&server.bodies)
        .map(|(a, b)| {
            (quantize::position_from(a.position) - quantize::position_from(b.position)).length()
        })
        .fold(0.0, f64::max);
    assert!(worst <= 0.01, "the view is {worst} m off");
}

fn budgeted_cubes(client_kbps: u32, interest_radius: f64) -> ServerCore {
    let source = library::builtin("cubes-901").expect("built in").to_string();
    let world = library::load_scene("cubes-901")
        .and_then(|s| s.build())
        .expect("cubes-901 builds");
    let config = ServerConfig {
        snapshot_hz: 60,
        adaptive_tick_rate: false,
        client_kbps,
        interest_radius: Some(interest_radius),
        ..ServerConfig::default()
    };
    ServerCore::new(config, source, world).expect("valid server")
}

#[test]
fn under_a_tight_budget_every_snapshot_goes_with_the_own_avatar_and_the_budget_holds() {
    let kbps = 64;
    let mut h = Harness::new(budgeted_cubes(kbps, 0.0), 21);
    h.add_client("tight", LinkConfig::with_rtt(Duration::from_millis(40)));
    h.run(Duration::from_secs(1), STEP, send_idle_inputs);
    let bytes_before = h.peers[0].down.bytes_sent;
    let measured = Duration::from_secs(3);
    h.run(measured, STEP, send_idle_inputs);
    let bytes = h.peers[0].down.bytes_sent - bytes_before;
    assert_eq!(h.server.counters().snapshots_unencodable, 0);
    // The budget counts the datagrams' bytes (before QUIC and UDP headers).
    let sent_kbps = bytes as f64 * 8.0 / measured.as_secs_f64() / 1000.0;
    assert!(
        sent_kbps <= f64::from(kbps) * 1.05,
        "{sent_kbps:.1} kbit/s under a {kbps} kbit/s budget"
    );
    // 900 falling cubes do not fit: the view is chosen, yet every snapshot
    // still comes, and each carries this client's avatar.
    let avatar = h.peers[0].core.welcome().expect("welcomed").avatar;
    let snapshots = h.peers[0].core.snapshots();
    let ticks: Vec<u64> = snapshots.iter().map(|s| s.tick).collect();
    assert_eq!(ticks.len(), 64);
    assert!(
        ticks.windows(2).all(|w| w[1] == w[0] + 1),
        "a snapshot every tick: {ticks:?}"
    );
    for s in snapshots.iter() {
        assert!(
            s.particles.contains_key(&avatar),
            "tick {} lacks the avatar",
            s.tick
        );
        assert!(
            s.bodies.len() < 900,
            "tick {}: all {} bodies fit",
            s.tick,
            s.bodies.len()
        );
    }
    // Priority rotates: over the buffer's 64 snapshots many bodies were sent.
    let mut seen: Vec<u32> = snapshots.iter().flat_map(|s| s.bodies.keys()).collect();
    seen.sort_unstable();
    seen.dedup();
    assert!(
        seen.len() > 100,
        "only {} bodies were refreshed",
        seen.len()
    );
}

#[test]
fn beyond_the_interest_radius_bodies_are_sent_rarely() {
    let radius = 4.0;
    let mut h = Harness::new(budgeted_cubes(0, radius), 22);
    h.add_client("nearby", LinkConfig::with_rtt(Duration::from_millis(40)));
    h.run(Duration::from_millis(1500), STEP, send_idle_inputs);
    assert_eq!(h.server.counters().snapshots_unencodable, 0);
    let avatar = h.peers[0].core.welcome().expect("welcomed").avatar;
    let snapshots = h.peers[0].core.snapshots();
    let centre = snapshots
        .newest()
        .and_then(|s| s.particles.get(&avatar))
        .map(|p| quantize::position_from(p.position))
        .expect("the avatar is in the newest snapshot");
    // Sends per body over the buffer's snapshots (about the last second),
    // for bodies well inside and well outside the radius.
    let (mut near, mut far) = ((0usize, 0usize), (0usize, 0usize));
    for b in capture_snapshot(h.server.world()).bodies {
        let distance = quantize::position_from(b.position).distance(centre);
        let sends = snapshots
            .iter()
            .filter(|s| s.bodies.contains_key(&b.id))
            .count();
        if distance < radius - 1.0 {
            near = (near.0 + sends, near.1 + 1);
        } else if distance > radius + 1.0 {
            far = (far.0 + sends, far.1 + 1);
        }
    }
    assert!(near.1 > 0 && far.1 > 100, "near {near:?}, far {far:?}");
    let per_near = near.0 as f64 / near.1 as f64;
    let per_far = far.0 as f64 / far.1 as f64;
    // About one in fifty snapshots beyond the radius.
    assert!(
        per_far <= 3.0,
        "{per_far:.1} sends per far body in 64 snapshots"
    );
    assert!(
        per_near >= 10.0 * per_far,
        "near {per_near:.1}, far {per_far:.1}"
    );
}
