//! Inputs at the snapshot rate: one datagram per snapshot interval carries
//! the inputs of the ticks up to the next one and repeats the newest few, so
//! half the datagrams of one-per-tick still put the input for every tick in
//! front of the server in time over a lossy, duplicating, reordering link;
//! the server keeps the first copy of each tick's input and applies it once.

use std::time::Duration;

use quiver_client::bot::{Behaviour, Brain};
use quiver_client::core::{ClientCounters, ClientMetrics, ClientOptions, InputRate};
use quiver_tests::harness::{Harness, playground_server};
use quiver_tests::link::LinkConfig;

/// What one run of a bot at `rate` gave.
struct Run {
    counters: ClientCounters,
    metrics: ClientMetrics,
    server_ticks: u64,
    inputs_applied: u64,
}

/// One wandering bot (no prediction: this is about the inputs) at `rate`
/// over a 60 ms link that loses `loss` each way and duplicates and reorders
/// a tenth, for `seconds`; its frames come as often as its core asks.
fn play(rate: InputRate, loss: f64, seconds: f64) -> Run {
    let mut h = Harness::new(playground_server(4), 11);
    let link = LinkConfig {
        loss,
        duplicate: 0.1,
        reorder: 0.1,
        ..LinkConfig::with_rtt(Duration::from_millis(60))
    };
    let options = ClientOptions {
        prediction: None,
        input_rate: rate,
        ..ClientOptions::default()
    };
    h.add_client_with("bot", link, options);
    let mut brain = Brain::new(Behaviour::Wander, 5);
    let mut next_frame = Duration::ZERO;
    h.run(
        Duration::from_secs_f64(seconds),
        Duration::from_millis(1),
        |h| {
            if h.now >= next_frame {
                let now = h.now;
                let core = &mut h.peers[0].core;
                let controls = brain.controls(now, core);
                core.update(now, controls);
                next_frame = now + core.update_interval().unwrap_or(Duration::from_millis(16));
            }
        },
    );
    let core = &h.peers[0].core;
    Run {
        counters: core.counters(),
        metrics: core.metrics().clone(),
        server_ticks: h.server.tick_count(),
        inputs_applied: h.server.counters().inputs_applied,
    }
}

#[test]
fn half_the_datagrams_still_bring_every_input_in_time_through_loss() {
    let per_tick = play(InputRate::Tick, 0.2, 8.0);
    let per_snapshot = play(InputRate::Snapshot, 0.2, 8.0);
    for (name, run) in [("tick", &per_tick), ("snapshot", &per_snapshot)] {
        println!(
            "{name}: {} inputs in {} datagrams, {} late of {} snapshots; server applied {} in {} ticks",
            run.counters.inputs_sent,
            run.counters.input_datagrams,
            run.metrics.inputs_late,
            run.metrics.snapshots_received,
            run.inputs_applied,
            run.server_ticks,
        );
    }
    let ratio =
        per_snapshot.counters.input_datagrams as f64 / per_tick.counters.input_datagrams as f64;
    assert!(
        (0.4..0.6).contains(&ratio),
        "snapshot-rate datagrams / tick-rate datagrams = {ratio:.3}"
    );
    // Every tick gets one input (it was filed ahead), in both runs.
    let filed_ratio =
        per_snapshot.counters.inputs_sent as f64 / per_tick.counters.inputs_sent as f64;
    assert!((0.95..1.05).contains(&filed_ratio), "{filed_ratio:.3}");
    // At a fifth lost each way an input whose first two copies are lost is
    // late whatever the rate: about 4% of snapshots report one in both runs,
    // since the lead covers the snapshot rate's wider spacing of copies. At
    // these counts (5 to 9 of ~190 for either rate over link seeds 1 to 6)
    // the bound allows the spread between two seeded runs, not a trend.
    let (late_tick, late_snapshot) = (
        per_tick.metrics.inputs_late,
        per_snapshot.metrics.inputs_late,
    );
    assert!(
        late_snapshot <= late_tick * 3 / 2 + 2,
        "late inputs: {late_snapshot} at the snapshot rate, {late_tick} at the tick rate"
    );
    // Duplicated and repeated copies are applied once: one input per tick.
    assert!(
        per_snapshot.inputs_applied <= per_snapshot.server_ticks,
        "{} applied in {} ticks",
        per_snapshot.inputs_applied,
        per_snapshot.server_ticks
    );
}
