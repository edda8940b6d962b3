//! Time synchronisation: where the server's clock is, as seen from here.
//!
//! Every snapshot says the server's simulated time `τ` at its tick; it arrives
//! at local time `r`. A sample `s = τ - r` is the clock offset minus that
//! packet's one-way delay. The *largest* sample in a sliding window is the
//! least delayed packet, so `now + s_max` is the server time of a snapshot that
//! would arrive now on the fastest path. One late packet lowers only its own
//! sample and never moves the estimate; the estimate itself follows the window
//! maximum with a time constant (no jumps), and snaps only after a real clock
//! change (more than [`RESYNC`] away).
//!
//! A sample's *lateness* `s_max - s` is the jitter: its high quantile tells the
//! interpolation how far behind to render.
//!
//! The round-trip time comes from `Ping`/`Pong` on the control stream (a
//! stream retransmission only inflates a sample, which the windowed minimum
//! ignores), smoothed the same way.
//!
//! The tick clock maps server time to ticks from an anchor (a tick and its
//! time, reset at every tick-rate change), so a tick-rate change is followed at
//! once.

use std::collections::VecDeque;
use std::time::Duration;

/// How long samples stay in the windows.
pub const WINDOW: Duration = Duration::from_secs(3);
/// Time constant with which the offset follows the window's best sample.
pub const OFFSET_SMOOTHING: f64 = 0.5;
/// An offset change this large is a new clock, adopted at once (s).
pub const RESYNC: f64 = 0.25;

#[derive(Clone, Debug)]
struct Sample {
    at: Duration,
    value: f64,
}

/// A sliding window of samples that answers its maximum and quantiles.
#[derive(Clone, Debug, Default)]
struct Window {
    samples: VecDeque<Sample>,
    /// The samples' values, ascending (`total_cmp`). PERF: a quantile is
    /// asked every frame; kept in order, it is one read, not a select over
    /// the window (each push or expiry moves a few hundred bytes instead).
    sorted: Vec<f64>,
}

impl Window {
    fn push(&mut self, at: Duration, value: f64) {
        self.samples.push_back(Sample { at, value });
        let place = self.sorted.partition_point(|v| v.total_cmp(&value).is_le());
        self.sorted.insert(place, value);
        while self
            .samples
            .front()
            .is_some_and(|s| at.saturating_sub(s.at) > WINDOW)
        {
            if let Some(old) = self.samples.pop_front()
                && let Ok(k) = self.sorted.binary_search_by(|v| v.total_cmp(&old.value))
            {
                self.sorted.remove(k);
            }
        }
    }

    fn max(&self) -> Option<f64> {
        self.sorted.last().copied()
    }

    fn min(&self) -> Option<f64> {
        self.sorted.first().copied()
    }

    /// The `q` quantile (0..=1) of `reference - value` over the window:
    /// the value a sort of those gaps would put at `q`'s index. A gap falls
    /// as its value rises, so it is the gap of the value at the mirrored
    /// index in ascending order.
    fn spread_quantile(&self, reference: f64, q: f64) -> f64 {
        let n = self.sorted.len();
        if n == 0 {
            return 0.0;
        }
        let index = ((n - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize;
        (reference - self.sorted[n - 1 - index]).max(0.0)
    }
}

/// Moves `current` toward `target` with time constant `tau` over `elapsed`.
fn follow(current: f64, target: f64, elapsed: f64, tau: f64) -> f64 {
    let blend = 1.0 - (-elapsed / tau).exp();
    current + (target - current) * blend
}

/// The client's view of the server clock.
#[derive(Clone, Debug, Default)]
pub struct TimeSync {
    offsets: Window,
    offset: Option<f64>,
    last_update: Duration,
    rtts: Window,
    rtt: Option<f64>,
    anchor_tick: u64,
    anchor_time: f64,
    dt: f64,
}

impl TimeSync {
    /// Starts the tick clock at the `Welcome`'s tick and step.
    pub fn new(tick: u64, dt: f64) -> Self {
        Self {
            anchor_tick: tick,
            anchor_time: tick as f64 * dt,
            dt,
            ..Self::default()
        }
    }

    /// A snapshot of `tick` at server time `server_time` arrived at `now`.
    pub fn on_snapshot(&mut self, now: Duration, tick: u64, server_time: f64) {
        if !server_time.is_finite() {
            return;
        }
        let sample = server_time - now.as_secs_f64();
        self.offsets.push(now, sample);
        let best = self.offsets.max().unwrap_or(sample);
        self.offset = Some(match self.offset {
            Some(current) if (best - current).abs() <= RESYNC => {
                let elapsed = now.saturating_sub(self.last_update).as_secs_f64();
                follow(current, best, elapsed, OFFSET_SMOOTHING)
            }
            _ => best,
        });
        self.last_update = now;
        if tick >= self.anchor_tick {
            self.anchor_tick = tick;
            self.anchor_time = server_time;
        }
    }

    /// The server changed its step: from `tick` on, `dt`.
    pub fn on_tick_rate(&mut self, tick: u64, dt: f64) {
        if dt > 0.0 && dt.is_finite() {
            self.anchor_time = self.time_of_tick(tick);
            self.anchor_tick = tick;
            self.dt = dt;
        }
    }

    /// A round trip of `rtt` was measured at `now`.
    pub fn on_rtt(&mut self, now: Duration, rtt: Duration) {
        let sample = rtt.as_secs_f64();
        self.rtts.push(now, sample);
        let best = self.rtts.min().unwrap_or(sample);
        self.rtt = Some(match self.rtt {
            Some(current) => follow(current, best, 0.25, OFFSET_SMOOTHING),
            None => best,
        });
    }

    pub fn is_synced(&self) -> bool {
        self.offset.is_some()
    }

    /// The smoothed round-trip time (s); 0 until measured.
    pub fn rtt(&self) -> f64 {
        self.rtt.unwrap_or(0.0)
    }

    /// The server time of a snapshot arriving now on the fastest path (s).
    pub fn arrival_time(&self, now: Duration) -> Option<f64> {
        self.offset.map(|o| now.as_secs_f64() + o)
    }

    /// The server's time now: the fastest arrival plus the one-way delay.
    pub fn server_time(&self, now: Duration) -> Option<f64> {
        self.arrival_time(now).map(|t| t + self.rtt() / 2.0)
    }

    /// The `q` quantile of snapshot lateness in the window (s).
    pub fn jitter(&self, q: f64) -> f64 {
        match self.offsets.max() {
            Some(best) => self.offsets.spread_quantile(best, q),
            None => 0.0,
        }
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The tick whose step ends at server time `time` (fractional).
    pub fn tick_at(&self, time: f64) -> f64 {
        if self.dt <= 0.0 {
            return self.anchor_tick as f64;
        }
        self.anchor_tick as f64 + (time - self.anchor_time) / self.dt
    }

    /// The server time at which tick `tick` ends.
    pub fn time_of_tick(&self, tick: u64) -> f64 {
        self.anchor_time + (tick as f64 - self.anchor_tick as f64) * self.dt
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The quantile as a sort of every gap in the window gives it.
    fn sorted_gap_quantile(values: &[f64], reference: f64, q: f64) -> f64 {
        let mut gaps: Vec<f64> = values.iter().map(|v| (reference - v).max(0.0)).collect();
        gaps.sort_by(f64::total_cmp);
        let index = ((gaps.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize;
        gaps[index]
    }

    #[test]
    fn window_quantiles_are_those_of_sorting_the_gaps_as_samples_expire() {
        let mut window = Window::default();
        let mut rng = quiver_physics::rng::SplitMix64::new(7);
        let mut kept: VecDeque<(Duration, f64)> = VecDeque::new();
        for i in 0..2_000u64 {
            let at = Duration::from_millis(i * 17);
            // Coarse values, so that ties are common.
            let value = (rng.next_u64() % 64) as f64 * 0.001 - 0.02;
            window.push(at, value);
            kept.push_back((at, value));
            while kept.front().is_some_and(|(t, _)| at - *t > WINDOW) {
                kept.pop_front();
            }
            let values: Vec<f64> = kept.iter().map(|(_, v)| *v).collect();
            let best = window.max().unwrap_or(0.0);
            for q in [0.0, 0.5, 0.9, 0.95, 1.0] {
                let quick = window.spread_quantile(best, q);
                let sorted = sorted_gap_quantile(&values, best, q);
                assert_eq!(quick.to_bits(), sorted.to_bits(), "sample {i}, q {q}");
            }
        }
        assert_eq!(window.sorted.len(), kept.len());
    }

    fn ms(v: u64) -> Duration {
        Duration::from_millis(v)
    }

    #[test]
    fn offset_follows_the_fastest_packets_and_ignores_a_late_one() {
        let mut sync = TimeSync::new(0, 1.0 / 60.0);
        // The server clock is 5 s ahead; packets take 40 ms, one takes 300 ms.
        for i in 0..60u64 {
            let sent = 5.0 + i as f64 / 30.0;
            let delay = if i == 40 { 0.3 } else { 0.04 };
            let arrival = Duration::from_secs_f64(sent - 5.0 + delay);
            sync.on_snapshot(arrival, i * 2, sent);
        }
        let now = Duration::from_secs(2);
        let arrival = sync.arrival_time(now).expect("synced");
        assert!(
            (arrival - (5.0 + 2.0 - 0.04)).abs() < 1e-6,
            "arrival estimate {arrival}"
        );
        // The late packet shows as jitter in the tail, not in the median.
        assert!(sync.jitter(0.5) < 1e-9);
        assert!(sync.jitter(1.0) > 0.25);
    }

    #[test]
    fn a_small_shift_is_followed_smoothly_and_a_large_one_at_once() {
        let mut sync = TimeSync::new(0, 0.01);
        sync.on_snapshot(ms(0), 0, 1.0);
        let before = sync.arrival_time(ms(0)).expect("synced");
        // Packets now arrive 20 ms earlier (a faster path): the window maximum
        // rises by 20 ms, the estimate follows over time, not in one sample.
        sync.on_snapshot(ms(100), 10, 1.12);
        let after_one = sync.arrival_time(ms(100)).expect("synced") - 0.1;
        assert!(after_one > before && after_one < before + 0.02 - 1e-3);
        // A clock 10 s away is adopted at once.
        sync.on_snapshot(ms(200), 20, 11.2);
        let jumped = sync.arrival_time(ms(200)).expect("synced");
        assert!((jumped - 11.2).abs() < 1e-9);
    }

    #[test]
    fn ticks_follow_a_tick_rate_change() {
        let mut sync = TimeSync::new(0, 1.0 / 60.0);
        sync.on_snapshot(ms(0), 60, 1.0);
        assert!((sync.tick_at(1.5) - 90.0).abs() < 1e-9);
        sync.on_tick_rate(90, 1.0 / 30.0);
        assert!((sync.time_of_tick(90) - 1.5).abs() < 1e-9);
        assert!((sync.tick_at(2.5) - 120.0).abs() < 1e-9);
    }

    #[test]
    fn rtt_takes_the_best_recent_sample() {
        let mut sync = TimeSync::new(0, 0.01);
        sync.on_rtt(ms(0), ms(100));
        sync.on_rtt(ms(250), ms(400)); // a retransmitted probe
        assert!((sync.rtt() - 0.1).abs() < 1e-9);
    }
}
