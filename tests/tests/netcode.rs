//! Netcode quality with the ground truth known (in-memory harness): the
//! issue's link of 100 ms RTT, 20 ms jitter and 5% loss.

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
}
