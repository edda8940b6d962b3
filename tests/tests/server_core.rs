//! The server core over simulated links: joining, snapshots, loss, timeouts,
//! refusals, tick-rate changes. No sockets, no sleeping.

use std::time::Duration;

use quiver_client::core::ClientPhase;
use quiver_physics::ParticleId;
use quiver_scene::Scene;
use quiver_server::core::{ServerConfig, ServerCore};
use quiver_tests::harness::Harness;
use quiver_tests::link::LinkConfig;

const FLOOR_SCENE: &str = r#"
[world]
iterations = 4

[[particle]]
position = [0.0, 0.0, 0.0]
mass = 0
name = "anchor"

[[constraint]]
kind = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]
"#;

const STEP: Duration = Duration::from_micros(16_667);

fn server(config: ServerConfig) -> ServerCore {
    let scene = Scene::from_str(FLOOR_SCENE, "floor").expect("test scene parses");
    let world = scene.build().expect("test scene builds");
    ServerCore::new(config, FLOOR_SCENE.to_string(), world).expect("valid server")
}

/// Every playing client sends one input per step, pushing along `movement`.
fn send_inputs(h: &mut Harness, movement: [f32; 3]) {
    let tick = h.server.tick_count() + 1;
    for peer in &mut h.peers {
        if peer.alive && matches!(peer.core.phase(), ClientPhase::Playing) {
            peer.core
                .send_input(tick, movement, false, false)
                .expect("input encodes");
        }
    }
}

fn join_and_play(clients: usize, link: LinkConfig, seconds: f64) -> Harness {
    let mut h = Harness::new(server(ServerConfig::default()), 42);
    for i in 0..clients {
        h.add_client(&format!("bot{i}"), link);
    }
    h.run(Duration::from_secs_f64(seconds), STEP, |h| {
        send_inputs(h, [0.0; 3])
    });
    h
}

#[test]
fn one_ten_and_a_hundred_clients_join_and_receive_snapshots() {
    for clients in [1usize, 10, 100] {
        let h = join_and_play(
            clients,
            LinkConfig::with_rtt(Duration::from_millis(40)),
            3.0,
        );
        assert_eq!(h.server.players(), clients);
        // 30 snapshots/s for about 3 s, minus the join round trip.
        for peer in &h.peers {
            assert_eq!(
                peer.core.phase(),
                &ClientPhase::Playing,
                "{clients} clients"
            );
            let complete = peer.core.counters().snapshots_complete;
            assert!(
                complete >= 80,
                "{clients} clients: only {complete} snapshots"
            );
        }
        assert!(h.server.counters().inputs_applied > 0);
    }
}

#[test]
fn loss_and_jitter_do_not_stop_the_server_or_starve_a_client() {
    let link = LinkConfig {
        latency: Duration::from_millis(50),
        jitter: Duration::from_millis(50),
        loss: 0.10,
        duplicate: 0.02,
        reorder: 0.05,
    };
    let h = join_and_play(10, link, 5.0);
    let ticks = h.server.counters().ticks;
    assert!(
        (295..=305).contains(&ticks),
        "the server ticked {ticks} times in 5 s"
    );
    for peer in &h.peers {
        let complete = peer.core.counters().snapshots_complete;
        // About 150 sent; 10% lost.
        assert!(
            complete >= 110,
            "a client completed only {complete} snapshots"
        );
    }
}

#[test]
fn a_vanished_client_is_dropped_after_the_idle_timeout_and_its_avatar_parked() {
    let config = ServerConfig {
        idle_timeout: Duration::from_secs(2),
        ..ServerConfig::default()
    };
    let mut h = Harness::new(server(config), 1);
    h.add_client("stays", LinkConfig::PERFECT);
    h.add_client("vanishes", LinkConfig::PERFECT);
    h.run(Duration::from_secs(1), STEP, |h| send_inputs(h, [0.0; 3]));
    let avatar = ParticleId(h.peers[1].core.welcome().expect("welcomed").avatar);
    assert!(h.server.world().particles().inverse_masses()[avatar.index()] > 0.0);
    h.peers[1].alive = false;
    h.run(Duration::from_secs(3), STEP, |h| send_inputs(h, [0.0; 3]));
    assert_eq!(h.server.players(), 1);
    assert_eq!(h.server.counters().timeouts, 1);
    assert!(h.server.session(h.peers[1].id).is_none());
    assert_eq!(
        h.server.world().particles().inverse_masses()[avatar.index()],
        0.0,
        "avatar parked"
    );
    assert!(h.peers[0].connected, "the other client is still served");
}

#[test]
fn one_client_more_than_max_clients_gets_a_clear_refusal() {
    let config = ServerConfig {
        max_clients: 3,
        ..ServerConfig::default()
    };
    let mut h = Harness::new(server(config), 2);
    for i in 0..4 {
        h.add_client(&format!("p{i}"), LinkConfig::PERFECT);
        h.step(STEP);
    }
    h.run(Duration::from_millis(200), STEP, |_| {});
    assert_eq!(h.server.players(), 3);
    let refused = &h.peers[3];
    assert!(!refused.connected);
    match refused.core.phase() {
        ClientPhase::Closed(reason) => {
            assert!(reason.contains("server full: 3/3 players"), "{reason}")
        }
        other => panic!("the fourth client is {other:?}"),
    }
    assert_eq!(h.server.counters().refused, 1);
}

#[test]
fn a_wrong_protocol_version_is_refused_with_both_versions_named() {
    let mut server = server(ServerConfig::default());
    let client = server.connect(Duration::ZERO, 1160);
    let hello = quiver_protocol::control::ClientControl::Hello {
        version: 99,
        name: "old".into(),
        token: None,
    };
    server.handle_control(Duration::ZERO, client, hello);
    let mut reasons = Vec::new();
    while let Some(t) = server.poll_transmit() {
        if let quiver_server::core::Transmit::Close { reason, .. } = t {
            reasons.push(reason);
        }
    }
    assert_eq!(reasons.len(), 1);
    let speaks = format!("speaks {}", quiver_protocol::PROTOCOL_VERSION);
    assert!(
        reasons[0].contains("99") && reasons[0].contains(&speaks),
        "{}",
        reasons[0]
    );
}

#[test]
fn inputs_move_only_the_senders_avatar() {
    let mut h = Harness::new(server(ServerConfig::default()), 3);
    h.add_client("mover", LinkConfig::PERFECT);
    h.add_client("still", LinkConfig::PERFECT);
    h.run(Duration::from_millis(500), STEP, |_| {});
    let avatar =
        |h: &Harness, i: usize| ParticleId(h.peers[i].core.welcome().expect("welcomed").avatar);
    let start: Vec<_> = (0..2)
        .map(|i| h.server.world().position(avatar(&h, i)).expect("avatar"))
        .collect();
    h.run(Duration::from_secs(1), STEP, |h| {
        let tick = h.server.tick_count() + 1;
        h.peers[0]
            .core
            .send_input(tick, [1.0, 0.0, 0.0], false, false)
            .expect("input");
    });
    let moved = h.server.world().position(avatar(&h, 0)).expect("avatar").x - start[0].x;
    let other = (h.server.world().position(avatar(&h, 1)).expect("avatar") - start[1]).length();
    assert!(moved > 1.0, "the mover moved {moved} m");
    assert!(other < 0.05, "the other avatar moved {other} m");
}

#[test]
fn garbage_datagrams_are_counted_and_dropped_while_others_are_served() {
    // Room for all 200 (by default so much garbage closes the connection:
    // server/tests/core_hardening.rs).
    let limits = quiver_server::core::RateLimits {
        malformed_per_sec: 1000,
        ..Default::default()
    };
    let config = ServerConfig {
        limits,
        ..ServerConfig::default()
    };
    let mut h = Harness::new(server(config), 4);
    h.add_client("honest", LinkConfig::PERFECT);
    h.add_client("noisy", LinkConfig::PERFECT);
    h.run(Duration::from_millis(300), STEP, |_| {});
    let noisy = h.peers[1].id;
    let before = h.peers[0].core.counters().snapshots_complete;
    for i in 0..200u32 {
        let now = h.now;
        h.server
            .handle_datagram(now, noisy, &i.to_le_bytes().repeat((i % 50) as usize));
        if i % 20 == 0 {
            h.step(STEP);
        }
    }
    h.run(Duration::from_millis(500), STEP, |h| {
        send_inputs(h, [0.0; 3])
    });
    assert!(
        h.server.counters().datagrams_malformed >= 150,
        "{:?}",
        h.server.counters()
    );
    assert!(h.peers[0].core.counters().snapshots_complete > before + 10);
}

#[test]
fn a_tick_rate_change_is_announced_and_keeps_every_velocity() {
    let mut h = Harness::new(server(ServerConfig::default()), 5);
    h.add_client("runner", LinkConfig::with_rtt(Duration::from_millis(20)));
    h.run(Duration::from_secs(1), STEP, |h| {
        send_inputs(h, [1.0, 0.0, 0.3])
    });
    let avatar = ParticleId(h.peers[0].core.welcome().expect("welcomed").avatar);
    let before = h.server.world().velocity_now(avatar).expect("avatar");
    assert!(before.length() > 1.0, "the avatar is moving: {before}");
    h.server.set_tick_rate(30).expect("valid rate");
    let after = h.server.world().velocity_now(avatar).expect("avatar");
    assert!(
        (after - before).length() < 1e-9 * before.length(),
        "{before} -> {after}"
    );
    assert!((h.server.world().dt() - 1.0 / 30.0).abs() < 1e-15);
    h.run(Duration::from_millis(500), STEP, |h| {
        send_inputs(h, [1.0, 0.0, 0.3])
    });
    assert_eq!(h.peers[0].core.counters().tick_rate_changes, 1);
    assert_eq!(h.peers[0].core.tick_hz(), 30);
    let ticks = h.server.counters().ticks;
    assert!(
        ticks < 60 + 20,
        "after the change the server ticks at 30 Hz ({ticks} ticks)"
    );
}

#[test]
fn an_overloaded_server_lowers_its_tick_rate_and_raises_it_back_when_load_falls() {
    let mut h = Harness::new(server(ServerConfig::default()), 6);
    h.add_client("watcher", LinkConfig::PERFECT);
    h.run(Duration::from_millis(300), STEP, |_| {});
    let avatar = ParticleId(h.peers[0].core.welcome().expect("welcomed").avatar);
    // A minute of 20 ms ticks against a 16.7 ms budget: the rate must fall.
    let before = h.server.world().velocity_now(avatar).expect("avatar");
    for _ in 0..60 {
        h.server.record_tick_time(Duration::from_millis(20), 1);
    }
    assert_eq!(h.server.tick_hz(), 45, "60 Hz lowered by a quarter");
    let after = h.server.world().velocity_now(avatar).expect("avatar");
    assert!(
        (after - before).length() <= 1e-9 * before.length().max(1.0),
        "{before} -> {after}"
    );
    assert!(
        (h.server.world().dt() - 1.0 / 45.0).abs() < 1e-15,
        "through World::set_dt"
    );
    h.run(Duration::from_millis(200), STEP, |_| {});
    assert_eq!(h.peers[0].core.tick_hz(), 45, "the client was told");
    // Still overloaded at 45 Hz (22 ms budget): lower again, not below the floor.
    for _ in 0..600 {
        h.server.record_tick_time(Duration::from_millis(200), 1);
    }
    assert_eq!(h.server.tick_hz(), ServerConfig::default().min_tick_hz);
    // Calm again: back up to the configured rate, window by window.
    for _ in 0..6000 {
        h.server.record_tick_time(Duration::from_micros(500), 1);
    }
    assert_eq!(h.server.tick_hz(), 60, "raised back to the configured rate");
    assert!(h.server.counters().tick_rate_changes >= 4);
}
