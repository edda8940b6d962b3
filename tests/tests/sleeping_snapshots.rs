//! A sleeping world over the wire: once the client acknowledged a sleeper's
//! state, its snapshots carry no bit of it, on the shared path (every client
//! the whole world as a delta) and on the selective one (a budget per
//! client); and a tick-rate change wakes the pile at rest.
//!
//! The pile is `sphere-pile`'s 4,096 free particles: one bit each would be
//! 512 bytes a snapshot, so a snapshot under that size carries none of them.

use std::time::Duration;

use quiver_client::core::{ClientOptions, Controls};
use quiver_physics::{DVec3, ParticleId};
use quiver_scene::{Scene, library};
use quiver_server::core::{AvatarConfig, ServerConfig, ServerCore, Transmit};
use quiver_tests::harness::{Harness, Sent};
use quiver_tests::link::LinkConfig;

const STEP: Duration = Duration::from_micros(16_667);
const PILE: usize = 4096;

/// A server on `sphere-pile` whose one avatar spawns far from the pile (so
/// it neither keeps the pile awake nor wakes it), snapshots chosen per
/// client under `client_kbps` (0: the shared path).
fn pile_server(client_kbps: u32) -> ServerCore {
    let source = library::builtin("sphere-pile").expect("sphere-pile is in the library");
    let world = Scene::from_str(source, "sphere-pile")
        .and_then(|s| s.build())
        .expect("sphere-pile builds");
    assert_eq!(world.particle_count(), PILE, "the pile's particles");
    let config = ServerConfig {
        max_clients: 1,
        adaptive_tick_rate: false,
        client_kbps,
        avatar: AvatarConfig {
            spawn: vec![DVec3::new(30.0, 1.0, 0.0)],
            ..AvatarConfig::default()
        },
        ..ServerConfig::default()
    };
    ServerCore::new(config, source.to_string(), world).expect("server")
}

/// One frame: the client sends its (idle) input, which carries its ack of
/// the newest snapshot it holds; then the harness steps.
fn play(h: &mut Harness, seen: impl FnMut(Sent<'_>)) {
    let now = h.now;
    h.peers[0].core.update(now, Controls::default());
    h.step_observed(STEP, seen);
}

/// Runs until the pile sleeps and the client has had time to hold all of
/// it, then returns the largest snapshot datagram of the next second.
fn largest_snapshot_once_asleep(client_kbps: u32) -> (Harness, usize) {
    let mut h = Harness::new(pile_server(client_kbps), 17);
    // Without prediction: a client predicting the scene re-steps all 4,096
    // spheres on every correction, which is the client's cost, not the wire's.
    let options = ClientOptions {
        prediction: None,
        ..ClientOptions::default()
    };
    let rtt = LinkConfig::with_rtt(Duration::from_millis(20));
    h.add_client_with("watcher", rtt, options);
    // Settles in under 1 s; the rest is for a budgeted client to catch up.
    for _ in 0..360 {
        play(&mut h, |_| {});
    }
    let counts = h.server.sleep_counts();
    assert!(
        counts.asleep as usize >= PILE,
        "the pile sleeps: {counts:?}"
    );
    let mut largest = 0;
    for _ in 0..60 {
        play(&mut h, |sent| {
            if let Sent::Server(Transmit::Datagram { bytes, .. }) = sent {
                largest = largest.max(bytes.len());
            }
        });
    }
    assert!(largest > 0, "snapshots were sent");
    let id = h.peers[0].id;
    let acked = h.server.session(id).map_or(0, |s| s.ack_snapshot_tick);
    assert!(
        acked > h.server.tick_count() - 10,
        "the client acknowledges snapshots (newest {acked})"
    );
    (h, largest)
}

/// No snapshot datagram once the pile sleeps is as large as one bit per
/// sleeper would make it.
fn assert_sleepers_cost_nothing(client_kbps: u32) {
    let (_, largest) = largest_snapshot_once_asleep(client_kbps);
    assert!(
        largest < PILE / 8,
        "a snapshot of {largest} bytes carries bits of sleepers"
    );
}

#[test]
fn a_sleeping_pile_costs_a_client_nothing_once_acknowledged_on_the_shared_path() {
    assert_sleepers_cost_nothing(0);
}

#[test]
fn a_sleeping_pile_costs_a_client_nothing_once_acknowledged_under_a_budget() {
    assert_sleepers_cost_nothing(256);
}

#[test]
fn a_tick_rate_change_wakes_the_pile_at_rest_and_without_a_pop() {
    let (mut h, _) = largest_snapshot_once_asleep(0);
    let pile: Vec<ParticleId> = (0..PILE as u32).map(ParticleId).collect();
    let before: Vec<DVec3> = h.server.world().particles().positions()[..PILE].to_vec();
    h.server.set_tick_rate(30).expect("30 Hz is a valid rate");
    let world = h.server.world();
    assert_eq!(world.asleep_count(), 0, "the change wakes everything");
    for &id in &pile {
        assert_eq!(
            world.velocity(id).expect("a pile particle"),
            DVec3::ZERO,
            "{id:?} wakes at rest"
        );
    }
    // One step at the new rate: no sphere moves more than 1 mm plus what
    // gravity gives it from rest.
    let dt = h.server.world().dt();
    let start = h.server.world().step_count();
    for _ in 0..4 {
        if h.server.world().step_count() > start {
            break;
        }
        play(&mut h, |_| {});
    }
    assert_eq!(
        h.server.world().step_count(),
        start + 1,
        "one step at 30 Hz"
    );
    let gravity = 9.81 * dt * dt;
    let after = &h.server.world().particles().positions()[..PILE];
    let jump = before
        .iter()
        .zip(after)
        .map(|(a, b)| a.distance(*b))
        .fold(0.0, f64::max);
    assert!(
        jump < 1e-3 + gravity,
        "a woken sphere jumped {jump} m in a step"
    );
}
