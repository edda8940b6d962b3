//! What both binaries say about their own process: its CPU time, which the
//! server puts in its stats messages and the load test divides by the
//! bot-seconds it ran.

/// User plus system CPU time of this process so far (s); `None` where the
/// platform does not say.
#[cfg(unix)]
pub fn cpu_seconds() -> Option<f64> {
    use nix::sys::resource::{UsageWho, getrusage};
    use nix::sys::time::TimeValLike;
    let usage = getrusage(UsageWho::RUSAGE_SELF).ok()?;
    let micros = usage.user_time().num_microseconds() + usage.system_time().num_microseconds();
    Some(micros as f64 / 1e6)
}

#[cfg(not(unix))]
pub fn cpu_seconds() -> Option<f64> {
    None
}

#[cfg(test)]
mod tests {
    #[test]
    fn cpu_time_grows_with_work() {
        let before = super::cpu_seconds().expect("unix says");
        // Work until the clock (10 ms or finer) has moved, bounded in count.
        let mut x = 1u64;
        let mut after = before;
        for _ in 0..2_000 {
            for i in 0..100_000u64 {
                x = x.wrapping_mul(6364136223846793005).wrapping_add(i);
            }
            after = super::cpu_seconds().expect("unix says");
            if after > before {
                break;
            }
        }
        std::hint::black_box(x);
        assert!(after > before, "{before} then {after}");
    }
}
