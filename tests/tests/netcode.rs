//! Netcode quality with the ground truth known (in-memory harness), on a bad
//! link (`QualityConfig::default()`): 100 ms RTT, 20 ms jitter and 5% loss.

use quiver_tests::netcode::{QualityConfig, measure};

#[test]
fn interpolation_and_prediction_stay_close_to_the_truth_on_a_bad_link() {
    let q = measure(QualityConfig::default());
    println!("{q:#?}");
    assert!(q.interpolated_samples > 1000, "{q:?}");
    assert!(q.predicted_samples > 300, "{q:?}");
    // Remote bodies: lerp between 30 Hz snapshots of avatars moving at up to
    // 6 m/s, plus quantisation; a lost run longer than the delay extrapolates.
    assert!(q.interpolation_rms_m < 0.01, "{q:?}");
    // Within the interest radius, where every snapshot can carry them, the
    // error is lerp and quantisation alone: a few millimetres (those
    // beyond it are sent a few times a second and make up the rest).
    assert!(q.near_samples > q.interpolated_samples / 4, "{q:?}");
    assert!(q.near_interpolation_rms_m < 0.003, "{q:?}");
    // The own avatar as shown against where the server put it at that tick.
    assert!(q.predicted_rms_m < 0.06, "{q:?}");
    // No frame shows a correction jump larger than 6 cm, and nothing snaps.
    assert!(q.largest_visible_correction_m < 0.06, "{q:?}");
    assert_eq!(q.snaps, 0, "{q:?}");
    // About 100 ms at 30 snapshots/s, plus the jitter allowance.
    assert!((90.0..250.0).contains(&q.mean_delay_ms), "{q:?}");
    assert!(q.snapshots_received <= q.snapshots_expected);
}

#[test]
fn a_clean_link_is_nearly_exact() {
    let q = measure(QualityConfig {
        rtt: std::time::Duration::from_millis(50),
        jitter: std::time::Duration::ZERO,
        loss: 0.0,
        seconds: 8.0,
        ..QualityConfig::default()
    });
    println!("{q:#?}");
    assert_eq!(q.snapshots_received, q.snapshots_expected, "{q:?}");
    assert!(q.interpolation_rms_m < 0.02, "{q:?}");
    assert!(q.predicted_rms_m < 0.01, "{q:?}");
    assert!(q.largest_visible_correction_m < 0.02, "{q:?}");
    // A rewind and replay at every snapshot, over the input lead's few ticks.
    assert_eq!(q.reconciliations, q.snapshots_received, "{q:?}");
    assert!(q.ticks_replayed >= q.reconciliations, "{q:?}");
}

#[test]
fn a_tick_rate_change_is_followed_at_once_by_the_prediction() {
    use std::time::Duration;

    use quiver_client::bot::{Behaviour, Brain};
    use quiver_tests::harness::{Harness, playground_server};
    use quiver_tests::link::LinkConfig;

    let server = playground_server(8);
    let mut h = Harness::new(server, 5);
    h.add_client("mover", LinkConfig::with_rtt(Duration::from_millis(60)));
    let mut brain = Brain::new(Behaviour::Wander, 1);
    let step = Duration::from_millis(4);
    let mut frame = 0u32;
    let mut play = |h: &mut Harness, seconds: f64| {
        let end = h.now + Duration::from_secs_f64(seconds);
        while h.now < end {
            if frame.is_multiple_of(4) {
                let now = h.now;
                let peer = &mut h.peers[0];
                let controls = brain.controls(now, &peer.core);
                peer.core.update(now, controls);
            }
            frame += 1;
            h.step(step);
        }
    };
    play(&mut h, 3.0);
    let before = h.peers[0].core.metrics().prediction_error_m.count();
    h.server.set_tick_rate(30).expect("30 Hz is allowed");
    play(&mut h, 0.5);
    let core = &h.peers[0].core;
    assert_eq!(core.tick_hz(), 30);
    let predictor = core.predictor().expect("prediction runs");
    assert!((predictor.world().dt() - 1.0 / 30.0).abs() < 1e-12);
    play(&mut h, 3.0);
    let metrics = h.peers[0].core.metrics();
    assert!(metrics.prediction_error_m.count() > before + 50);
    // After the change the prediction keeps matching the server.
    assert!(
        metrics.longest_error_run < 0.2,
        "error above 10 cm for {} s",
        metrics.longest_error_run
    );
    assert!(
        h.peers[0].core.metrics().largest_error_after_warm_up < 0.1,
        "{metrics:?}"
    );
}
