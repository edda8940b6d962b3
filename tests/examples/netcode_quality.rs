//! Prints the netcode quality table of `docs/NETCODE.md`: for 0/1/5/10% loss
//! and 0/50/150 ms RTT (20 ms jitter where the RTT is not 0), the errors of
//! interpolated remote bodies (all, and those within the interest radius of
//! the observer) and of the predicted avatar against the server's truth, the
//! largest visible correction, and the interpolation delay.
//!
//! `cargo run --release -p quiver-tests --example netcode_quality [SECONDS]`

use std::time::Duration;

use quiver_tests::netcode::{QualityConfig, measure};

fn main() {
    let seconds: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(20.0);
    println!(
        "| RTT | jitter | loss | delay (ms) | interp. RMS (mm) | interp. max (mm) | near: RMS / max (mm) | predicted RMS (mm) | predicted max (mm) | largest visible correction (mm) | corrections > 1 cm | snapshots recv/exp |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for rtt in [0u64, 50, 150] {
        for loss in [0.0, 0.01, 0.05, 0.10] {
            let jitter = if rtt == 0 { 0 } else { 20 };
            let q = measure(QualityConfig {
                rtt: Duration::from_millis(rtt),
                jitter: Duration::from_millis(jitter),
                loss,
                seconds,
                ..QualityConfig::default()
            });
            println!(
                "| {rtt} ms | {jitter} ms | {:.0}% | {:.0} | {:.1} | {:.1} | {:.1} / {:.1} | {:.1} | {:.1} | {:.1} | {} | {}/{} |",
                loss * 100.0,
                q.mean_delay_ms,
                q.interpolation_rms_m * 1e3,
                q.interpolation_max_m * 1e3,
                q.near_interpolation_rms_m * 1e3,
                q.near_interpolation_max_m * 1e3,
                q.predicted_rms_m * 1e3,
                q.predicted_max_m * 1e3,
                q.largest_visible_correction_m * 1e3,
                q.corrections,
                q.snapshots_received,
                q.snapshots_expected,
            );
        }
    }
}
