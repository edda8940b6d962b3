//! The server's own load: what each step cost (per stats period, for the
//! `Stats` message, and over the whole run), and the adaptive tick rate that
//! follows it. A window of [`LOAD_WINDOW`] steps whose 90th percentile is
//! over 90% of the step's budget lowers the rate by a quarter (not below the
//! floor); three calm windows in a row (under 40% of the next rate's budget)
//! raise it back toward the configured rate. Several windows, not one slow
//! step, decide, so a single hiccup never changes the rate.

use std::collections::VecDeque;
use std::time::Duration;

use quiver_protocol::stats::Histogram;

/// Steps in the window the adaptive tick rate judges.
pub const LOAD_WINDOW: usize = 60;

/// The rates the adaptive tick rate moves between.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rates {
    /// Whether the rate adapts at all.
    pub adaptive: bool,
    /// The rate it returns to.
    pub configured: u32,
    pub floor: u32,
    pub current: u32,
}

#[derive(Debug, Default)]
pub struct TickLoad {
    /// Step cost (ms) since the last stats message, and over the whole run.
    period_ms: Histogram,
    total_ms: Histogram,
    /// The steps of the window being filled (ms).
    window_ms: VecDeque<f64>,
    calm_windows: u32,
    last_stats: Duration,
    /// The process's CPU time (s) as the driver last read it.
    pub process_cpu_s: Option<f64>,
}

impl TickLoad {
    /// Files `steps` steps that took `elapsed` together; the rate the
    /// adaptive tick rate moves to, when a full window calls for a change.
    pub fn record(&mut self, elapsed: Duration, steps: u32, rates: Rates) -> Option<u32> {
        if steps == 0 {
            return None;
        }
        let per_step = elapsed.as_secs_f64() * 1e3 / f64::from(steps);
        for _ in 0..steps {
            self.period_ms.record(per_step);
            self.total_ms.record(per_step);
            self.window_ms.push_back(per_step);
        }
        if !rates.adaptive || self.window_ms.len() < LOAD_WINDOW {
            return None;
        }
        let mut window: Vec<f64> = self.window_ms.drain(..).collect();
        window.sort_by(f64::total_cmp);
        let p90 = window[window.len() * 9 / 10];
        let budget_ms = 1e3 / f64::from(rates.current);
        if p90 > 0.9 * budget_ms && rates.current > rates.floor {
            self.calm_windows = 0;
            return Some((rates.current * 3 / 4).max(rates.floor));
        }
        if rates.current < rates.configured {
            let higher = (rates.current * 4 / 3 + 1).min(rates.configured);
            if p90 < 0.4 * 1e3 / f64::from(higher) {
                self.calm_windows += 1;
                if self.calm_windows >= 3 {
                    self.calm_windows = 0;
                    return Some(higher);
                }
            } else {
                self.calm_windows = 0;
            }
        }
        None
    }

    /// The rate changed: steps timed at the old one say nothing of the new.
    pub fn rate_changed(&mut self) {
        self.window_ms.clear();
    }

    /// The operator chose the rate: calm counted before no longer counts.
    pub fn rate_chosen(&mut self) {
        self.calm_windows = 0;
    }

    /// Whether [`Self::stats_due`] would say so at `now`, without counting it.
    pub fn stats_due_at(&self, now: Duration, interval: Duration) -> bool {
        now.saturating_sub(self.last_stats) >= interval
    }

    /// Whether a `Stats` message is due at `now` (one per `interval`); if
    /// so, the next is `interval` from now.
    pub fn stats_due(&mut self, now: Duration, interval: Duration) -> bool {
        if self.stats_due_at(now, interval) {
            self.last_stats = now;
            true
        } else {
            false
        }
    }

    /// The median and 99th percentile of this period's steps (ms); the next
    /// period starts empty.
    pub fn take_period(&mut self) -> (f64, f64) {
        let quantiles = (self.period_ms.quantile(0.5), self.period_ms.quantile(0.99));
        self.period_ms.clear();
        quantiles
    }

    /// Step cost in milliseconds over the whole run.
    pub fn total_ms(&self) -> &Histogram {
        &self.total_ms
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rates(current: u32) -> Rates {
        Rates {
            adaptive: true,
            configured: 60,
            floor: 15,
            current,
        }
    }

    /// A window of steps costing `ms` each at `current` Hz.
    fn window(load: &mut TickLoad, ms: f64, current: u32) -> Option<u32> {
        let step = Duration::from_secs_f64(ms / 1e3);
        (0..LOAD_WINDOW)
            .map(|_| load.record(step, 1, rates(current)))
            .last()
            .flatten()
    }

    #[test]
    fn slow_windows_lower_the_rate_and_calm_ones_raise_it_back() {
        let mut load = TickLoad::default();
        assert_eq!(window(&mut load, 20.0, 60), Some(45), "over 90% of 16.7 ms");
        assert_eq!(window(&mut load, 20.0, 15), None, "not below the floor");
        assert_eq!(window(&mut load, 1.0, 45), None);
        assert_eq!(window(&mut load, 1.0, 45), None);
        assert_eq!(
            window(&mut load, 1.0, 45),
            Some(60),
            "the third calm window"
        );
        assert_eq!(window(&mut load, 1.0, 60), None, "at the configured rate");
        let fixed = Rates {
            adaptive: false,
            ..rates(60)
        };
        let step = Duration::from_millis(50);
        assert!((0..LOAD_WINDOW).all(|_| load.record(step, 1, fixed).is_none()));
        assert_eq!(load.total_ms().count(), 7 * LOAD_WINDOW as u64);
    }
}
