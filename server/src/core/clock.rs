//! Fixed-step scheduling: an accumulator of real time handed in by the driver,
//! stepped off in `dt` slices, at most `max_catch_up` per call.

use std::time::Duration;

#[derive(Debug)]
pub struct TickClock {
    last: Option<Duration>,
    accumulator: Duration,
    dt: Duration,
    /// Steps dropped because the server could not keep up.
    pub dropped_steps: u64,
}

impl TickClock {
    pub fn new(tick_hz: u32) -> Self {
        Self {
            last: None,
            accumulator: Duration::ZERO,
            dt: Duration::from_secs_f64(1.0 / f64::from(tick_hz)),
            dropped_steps: 0,
        }
    }

    pub fn dt(&self) -> Duration {
        self.dt
    }

    pub fn set_rate(&mut self, tick_hz: u32) {
        self.dt = Duration::from_secs_f64(1.0 / f64::from(tick_hz));
    }

    /// How many steps are due at `now` (at most `max_catch_up`).
    pub fn due(&mut self, now: Duration, max_catch_up: u32) -> u32 {
        let last = *self.last.get_or_insert(now);
        if now > last {
            self.accumulator += now - last;
        }
        self.last = Some(now.max(last));
        let mut steps = 0;
        while self.accumulator >= self.dt && steps < max_catch_up {
            self.accumulator -= self.dt;
            steps += 1;
        }
        if self.accumulator >= self.dt {
            let behind = (self.accumulator.as_secs_f64() / self.dt.as_secs_f64()) as u64;
            self.dropped_steps += behind;
            self.accumulator =
                Duration::from_secs_f64(self.accumulator.as_secs_f64() % self.dt.as_secs_f64());
        }
        steps
    }

    /// When the next step falls due.
    pub fn next_due(&self) -> Option<Duration> {
        self.last
            .map(|last| last + self.dt.saturating_sub(self.accumulator))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_follow_time_and_catch_up_is_bounded() {
        // Times in multiples of the clock's own dt: `Duration::from_secs_f64`
        // rounds 1/60 s to the nearest nanosecond, so round milliseconds would
        // fall on either side of a step depending on the toolchain.
        let mut clock = TickClock::new(60);
        let dt = clock.dt();
        let ms = Duration::from_millis(1);
        assert_eq!(clock.due(Duration::ZERO, 4), 0);
        assert_eq!(clock.due(dt + ms, 4), 1);
        assert_eq!(clock.due(dt * 3 + ms, 4), 2);
        // A one-second stall: four steps now, the rest dropped, not owed.
        let stalled = dt * 3 + ms + Duration::from_secs(1);
        assert_eq!(clock.due(stalled, 4), 4);
        assert!(clock.dropped_steps >= 50, "{}", clock.dropped_steps);
        let next = clock.next_due().expect("running");
        assert!(next > stalled && next <= stalled + dt, "{next:?}");
        assert_eq!(clock.due(next - ms, 4), 0);
        assert_eq!(clock.due(next, 4), 1);
    }
}
