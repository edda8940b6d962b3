//! What prediction costs a simulated player: a snapshot that confirms the
//! prediction needs no rewind, and replays stay within the replay budget
//! however long the input lead gets.

use std::time::Duration;

use quiver_client::bot::{Behaviour, Brain};
use quiver_client::core::replay_budget::REPLAY_SPEED;
use quiver_client::core::{ClientMetrics, ClientOptions, PredictionScope};
use quiver_tests::harness::{Harness, playground_server};
use quiver_tests::link::LinkConfig;

const DT: f64 = 1.0 / 60.0;

/// Plays `bots` bots of `behaviour` (players-only prediction, as the load
/// test's) with `options` over a `rtt_ms` link for `seconds`; their metrics.
fn play(
    bots: usize,
    behaviour: Behaviour,
    options: ClientOptions,
    rtt_ms: u64,
    seconds: f64,
) -> Vec<ClientMetrics> {
    let mut h = Harness::new(playground_server(8), 3);
    let mut brains = Vec::new();
    for k in 0..bots {
        let link = LinkConfig::with_rtt(Duration::from_millis(rtt_ms));
        h.add_client_with(&format!("bot-{k}"), link, options);
        brains.push(Brain::new(behaviour, 7 + k as u64));
    }
    // Frames every 16 ms, the harness stepping every 4 ms.
    let mut frame = 0u32;
    h.run(
        Duration::from_secs_f64(seconds),
        Duration::from_millis(4),
        |h| {
            if frame.is_multiple_of(4) {
                let now = h.now;
                for (peer, brain) in h.peers.iter_mut().zip(&mut brains) {
                    let controls = brain.controls(now, &peer.core);
                    peer.core.update(now, controls);
                }
            }
            frame += 1;
        },
    );
    h.peers.iter().map(|p| p.core.metrics().clone()).collect()
}

fn players_only() -> ClientOptions {
    ClientOptions {
        prediction: Some(PredictionScope::Players),
        ..ClientOptions::default()
    }
}

#[test]
fn a_lone_bot_on_a_clean_link_mostly_confirms_its_prediction() {
    let m = play(1, Behaviour::Wander, players_only(), 40, 6.0).remove(0);
    println!(
        "received {} confirmed {} reconciled {} replayed {} deferred {} error p50 {:.4} p99 {:.4}",
        m.snapshots_received,
        m.predictions_confirmed,
        m.reconciliations,
        m.ticks_replayed,
        m.reconciliations_deferred,
        m.prediction_error_m.quantile(0.5),
        m.prediction_error_m.quantile(0.99)
    );
    assert!(m.snapshots_received > 150, "{m:?}");
    // The same physics on both sides: alone, a snapshot only confirms what
    // was predicted (to the quantisation step), so nine in ten need no replay.
    assert!(
        m.predictions_confirmed * 10 >= m.snapshots_received * 9,
        "{m:?}"
    );
    assert!(m.ticks_replayed * 10 < m.snapshots_received, "{m:?}");
    assert_eq!(m.reconciliations_deferred, 0, "{m:?}");
    assert!(m.prediction_error_m.quantile(0.99) < 0.01, "{m:?}");
}

#[test]
fn replays_stay_within_the_budget_at_a_long_input_lead() {
    // Two bots chasing each other (so their predictions touch and need
    // replays), each sending inputs 0.3 s early: a rewind at every one of 30
    // snapshots a second would replay ~20 ticks each, 10x real time.
    let options = ClientOptions {
        input_margin: 0.3,
        ..players_only()
    };
    let seconds = 6.0;
    for m in play(2, Behaviour::Chase, options, 40, seconds) {
        println!(
            "received {} confirmed {} reconciled {} replayed {} deferred {} error p99 {:.4}",
            m.snapshots_received,
            m.predictions_confirmed,
            m.reconciliations,
            m.ticks_replayed,
            m.reconciliations_deferred,
            m.prediction_error_m.quantile(0.99)
        );
        let allowed = (seconds * REPLAY_SPEED / DT) as u64 + 64;
        assert!(m.ticks_replayed <= allowed, "{m:?}");
        assert!(m.reconciliations_deferred > 0, "{m:?}");
        // Thinned, not stopped: the prediction is still corrected often.
        assert!(m.reconciliations * 4 > m.snapshots_received, "{m:?}");
    }
}

#[test]
fn predicting_only_the_avatar_keeps_what_a_crowd_would_replay_and_still_corrects() {
    // Two bots chasing each other: predicting players, every snapshot with
    // the other in reach is a rewind; predicting the avatar alone, a
    // snapshot that matches the prediction is kept however near the other
    // is, and one that does not (a push) is still a rewind.
    let avatar_only = ClientOptions {
        prediction: Some(PredictionScope::Avatar),
        ..ClientOptions::default()
    };
    let sum = |ms: Vec<ClientMetrics>, f: fn(&ClientMetrics) -> u64| ms.iter().map(f).sum::<u64>();
    let players = play(2, Behaviour::Chase, players_only(), 40, 6.0);
    let avatar = play(2, Behaviour::Chase, avatar_only, 40, 6.0);
    let confirmed = |m: &ClientMetrics| m.predictions_confirmed;
    let replayed = |m: &ClientMetrics| m.ticks_replayed;
    let reconciled = |m: &ClientMetrics| m.reconciliations;
    let received = |m: &ClientMetrics| m.snapshots_received;
    println!(
        "players: confirmed {} replayed {}; avatar: confirmed {} replayed {} reconciled {}",
        sum(players.clone(), confirmed),
        sum(players.clone(), replayed),
        sum(avatar.clone(), confirmed),
        sum(avatar.clone(), replayed),
        sum(avatar.clone(), reconciled),
    );
    assert!(sum(avatar.clone(), received) > 300, "{avatar:?}");
    assert!(
        sum(avatar.clone(), confirmed) > sum(players.clone(), confirmed),
        "{avatar:?} {players:?}"
    );
    assert!(
        sum(avatar.clone(), replayed) < sum(players.clone(), replayed),
        "{avatar:?} {players:?}"
    );
    // Started once each, then rewound whenever the server disagreed.
    assert!(sum(avatar.clone(), reconciled) > 2, "{avatar:?}");
}
