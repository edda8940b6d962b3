//! Whether the world can be stepped at the rate asked for, found out before
//! the server listens: a world that parses and builds can still take longer
//! to step than a tick lasts, and a server that listened anyway would fall
//! behind from its first tick and answer nobody on time.
//!
//! [`measure`] steps a world built from the same scene (the server's own
//! world is never touched, so its bits are those of a server that did not
//! measure) on a thread of its own, at most [`PROBE_STEPS`] steps and
//! [`PROBE_TIME`] in all, and takes the median: the first step pays for
//! allocations the others do not. A first step still running after
//! [`FIRST_STEP_WAIT`] is not waited for: no tick rate of 1 Hz or more can
//! hold such a world, and the thread is left to finish that one step and
//! stop. [`plan`] then decides from the median and `--slow-world`
//! ([`SlowWorld`]), without a clock, so its rules are tested on their own.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use quiver_physics::World;

/// Steps measured at most.
pub const PROBE_STEPS: usize = 8;
/// Time spent measuring at most, once the first step is in.
pub const PROBE_TIME: Duration = Duration::from_secs(1);
/// How long the first step is waited for.
pub const FIRST_STEP_WAIT: Duration = Duration::from_secs(2);
/// The share of a lowered tick left to the step: the rest is for inputs,
/// snapshots and the network, which a tick also does.
pub const STEP_SHARE: f64 = 0.8;

/// What to do with a world whose step takes longer than a tick.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SlowWorld {
    /// Refuse to start, naming the step time and the rate it would hold.
    #[default]
    Refuse,
    /// Start at the highest rate the step leaves room for, with a warning.
    LowerRate,
    /// Start at the rate asked for, with a warning (the server drops the
    /// steps it cannot make and stays answerable).
    AsAsked,
}

/// How long a step took.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepTime {
    /// The median of this many steps.
    Median { median: Duration, steps: usize },
    /// The first step was still running after [`FIRST_STEP_WAIT`].
    Longer(Duration),
}

impl std::fmt::Display for StepTime {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Median { median, steps } => write!(
                f,
                "{:.1} ms (the median of {steps} steps)",
                median.as_secs_f64() * 1e3
            ),
            Self::Longer(wait) => write!(f, "over {wait:?} (the first step did not finish)"),
        }
    }
}

impl StepTime {
    /// The highest whole tick rate that leaves [`STEP_SHARE`] of each tick
    /// to this step, up to 1000 Hz; 0 when not even 1 Hz does.
    pub fn holds_hz(&self) -> u32 {
        match self {
            Self::Median { median, .. } => {
                let secs = median.as_secs_f64().max(1e-6);
                (STEP_SHARE / secs).floor().min(1000.0) as u32
            }
            Self::Longer(_) => 0,
        }
    }

    fn fits(&self, tick_hz: u32) -> bool {
        match self {
            Self::Median { median, .. } => median.as_secs_f64() * f64::from(tick_hz) <= 1.0,
            Self::Longer(_) => false,
        }
    }
}

/// How the server starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Plan {
    /// A step fits in a tick at the rate asked for.
    AsAsked,
    /// At this lower rate (`--slow-world lower-rate`).
    Lowered(u32),
    /// At the rate asked for though a step does not fit (`--slow-world as-asked`).
    Behind,
}

/// A world too slow for the rate asked for.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error(
    "the world's step takes {step}, longer than a tick at {tick_hz} Hz ({tick_ms:.1} ms); {}",
    advice(*holds_hz)
)]
pub struct TooSlow {
    pub step: StepTime,
    pub tick_hz: u32,
    pub tick_ms: f64,
    pub holds_hz: u32,
}

fn advice(holds_hz: u32) -> String {
    if holds_hz == 0 {
        "not even 1 Hz holds it: a smaller scene, or --slow-world as-asked".to_string()
    } else {
        format!(
            "it holds {holds_hz} Hz: --tick-hz {holds_hz}, --slow-world lower-rate, \
             or --slow-world as-asked"
        )
    }
}

/// How to start a world whose step took `step` at `tick_hz`.
pub fn plan(step: StepTime, tick_hz: u32, policy: SlowWorld) -> Result<Plan, TooSlow> {
    if step.fits(tick_hz) {
        return Ok(Plan::AsAsked);
    }
    let holds_hz = step.holds_hz().min(tick_hz.saturating_sub(1));
    let too_slow = TooSlow {
        step,
        tick_hz,
        tick_ms: 1e3 / f64::from(tick_hz.max(1)),
        holds_hz,
    };
    match policy {
        SlowWorld::Refuse => Err(too_slow),
        SlowWorld::LowerRate if holds_hz >= 1 => Ok(Plan::Lowered(holds_hz)),
        SlowWorld::LowerRate => Err(too_slow),
        SlowWorld::AsAsked => Ok(Plan::Behind),
    }
}

/// Steps `world` as [`PROBE_STEPS`], [`PROBE_TIME`] and [`FIRST_STEP_WAIT`]
/// allow, on a thread of its own (an error only when no thread can be made).
pub fn measure(mut world: World) -> std::io::Result<StepTime> {
    let (times, measured) = mpsc::channel();
    let stop = Arc::new(AtomicBool::new(false));
    let stopped = Arc::clone(&stop);
    std::thread::Builder::new()
        .name("step-probe".into())
        .spawn(move || {
            for _ in 0..PROBE_STEPS {
                if stopped.load(Ordering::Relaxed) {
                    break;
                }
                let began = Instant::now();
                world.step();
                if times.send(began.elapsed()).is_err() {
                    break;
                }
            }
        })?;
    let Ok(first) = measured.recv_timeout(FIRST_STEP_WAIT) else {
        stop.store(true, Ordering::Relaxed);
        return Ok(StepTime::Longer(FIRST_STEP_WAIT));
    };
    let until = Instant::now() + PROBE_TIME;
    let mut steps = vec![first.as_secs_f64()];
    while steps.len() < PROBE_STEPS {
        match measured.recv_timeout(until.saturating_duration_since(Instant::now())) {
            Ok(took) => steps.push(took.as_secs_f64()),
            Err(_) => break,
        }
    }
    stop.store(true, Ordering::Relaxed);
    let count = steps.len();
    Ok(StepTime::Median {
        median: Duration::from_secs_f64(quiver_physics::stats::median(&mut steps)),
        steps: count,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(ms: u64) -> StepTime {
        StepTime::Median {
            median: Duration::from_millis(ms),
            steps: PROBE_STEPS,
        }
    }

    #[test]
    fn a_step_that_fits_in_a_tick_starts_as_asked_whatever_the_policy() {
        for policy in [SlowWorld::Refuse, SlowWorld::LowerRate, SlowWorld::AsAsked] {
            assert_eq!(plan(ms(16), 60, policy), Ok(Plan::AsAsked));
            assert_eq!(plan(ms(1000), 1, policy), Ok(Plan::AsAsked));
        }
    }

    #[test]
    fn a_step_longer_than_a_tick_is_refused_lowered_or_run_behind() {
        let err = plan(ms(100), 60, SlowWorld::Refuse).expect_err("too slow");
        assert_eq!(err.holds_hz, 8);
        let text = err.to_string();
        assert!(
            text.contains("100.0 ms (the median of 8 steps)")
                && text.contains("at 60 Hz (16.7 ms)")
                && text.contains("--tick-hz 8"),
            "{text}"
        );
        assert_eq!(
            plan(ms(100), 60, SlowWorld::LowerRate),
            Ok(Plan::Lowered(8))
        );
        assert_eq!(plan(ms(100), 60, SlowWorld::AsAsked), Ok(Plan::Behind));
        // Just over a tick: the lowered rate is below the one asked for.
        assert_eq!(
            plan(ms(17), 60, SlowWorld::LowerRate),
            Ok(Plan::Lowered(47))
        );
        assert_eq!(
            plan(ms(3), 500, SlowWorld::LowerRate),
            Ok(Plan::Lowered(266))
        );
    }

    #[test]
    fn a_world_not_even_1_hz_holds_is_refused_unless_run_as_asked() {
        for step in [ms(1500), StepTime::Longer(FIRST_STEP_WAIT)] {
            let err = plan(step, 30, SlowWorld::LowerRate).expect_err("no rate holds");
            assert_eq!(err.holds_hz, 0);
            assert!(err.to_string().contains("not even 1 Hz"), "{err}");
            assert_eq!(plan(step, 30, SlowWorld::AsAsked), Ok(Plan::Behind));
        }
        let text = plan(StepTime::Longer(FIRST_STEP_WAIT), 30, SlowWorld::Refuse)
            .expect_err("too slow")
            .to_string();
        assert!(
            text.contains("over 2s (the first step did not finish)"),
            "{text}"
        );
    }
}
