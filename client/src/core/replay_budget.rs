//! How much replaying a client may do: a token bucket of prediction ticks.
//!
//! A reconciliation replays every tick predicted past the snapshot, so its
//! cost grows with the input lead. An overloaded client sees its round trip
//! grow (its own queues), raises its lead, and replays ever more ticks per
//! snapshot: a spiral. The bucket refills at a client option's simulated
//! seconds per second ([`REPLAY_SPEED`] by default, [`BOT_REPLAY_SPEED`] for
//! bots) and holds one full-lead replay; a reconciliation that does not fit
//! waits for a later snapshot (a full bucket lets any one through, leaving a
//! debt), so replays cost at most a fixed multiple of real time however long
//! the lead gets.

use std::time::Duration;

/// Simulated seconds of replay allowed per second of local time: a game
/// client at a 150 ms round trip replays ~6 (a 0.2 s lead at 30 snapshots a
/// second) and is never held back.
pub const REPLAY_SPEED: f64 = 8.0;
/// The same for bots, hundreds to a core: on loopback they replay under 1
/// (a lead of 1-2 ticks), so only an overloaded bot is held back, and its
/// replays stay at most twice its regular prediction.
pub const BOT_REPLAY_SPEED: f64 = 2.0;

/// The replay allowance, in ticks.
#[derive(Clone, Debug, Default)]
pub struct ReplayBudget {
    /// Ticks that may be replayed now; negative after a replay longer than
    /// the bucket (a debt paid off before the next one).
    credit: f64,
    capacity: f64,
    last_refill: Option<Duration>,
}

impl ReplayBudget {
    /// Adds what accrued since the last call at `now` at `speed` simulated
    /// seconds per second, for steps of `dt`, up to `capacity` ticks (one
    /// full-lead replay). Full at the first call.
    pub fn refill(&mut self, now: Duration, speed: f64, dt: f64, capacity: u64) {
        let capacity = capacity as f64;
        self.capacity = capacity;
        self.credit = match self.last_refill {
            None => capacity,
            Some(last) if dt > 0.0 => {
                let elapsed = now.saturating_sub(last).as_secs_f64();
                (self.credit + elapsed * speed.max(0.0) / dt).min(capacity)
            }
            Some(_) => self.credit,
        };
        self.last_refill = Some(now);
    }

    /// The longest replay allowed now (ticks). A full bucket allows any
    /// length, so a replay longer than the bucket (a snapshot older than a
    /// full lead, after a stall) is never put off for good; the debt it
    /// leaves keeps the average within the speed.
    pub fn allowance(&self) -> u64 {
        if self.capacity > 0.0 && self.credit >= self.capacity {
            u64::MAX
        } else {
            self.credit.max(0.0).floor() as u64
        }
    }

    /// Takes `ticks` replayed out of the bucket.
    pub fn spend(&mut self, ticks: u64) {
        self.credit -= ticks as f64;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1.0 / 60.0;

    #[test]
    fn starts_full_and_refills_at_the_replay_speed() {
        let mut budget = ReplayBudget::default();
        budget.refill(Duration::ZERO, REPLAY_SPEED, DT, 40);
        assert_eq!(budget.allowance(), u64::MAX, "full: any length");
        budget.spend(1);
        assert_eq!(budget.allowance(), 39);
        budget.spend(39);
        assert_eq!(budget.allowance(), 0);
        // 50 ms at 8x real time is 0.4 s of simulation: 24 ticks.
        budget.refill(Duration::from_millis(50), REPLAY_SPEED, DT, 40);
        assert_eq!(budget.allowance(), 24);
        budget.refill(Duration::from_secs(10), REPLAY_SPEED, DT, 40);
        assert_eq!(budget.allowance(), u64::MAX, "full again");
    }

    #[test]
    fn a_replay_longer_than_the_bucket_goes_when_full_and_leaves_a_debt() {
        let mut budget = ReplayBudget::default();
        budget.refill(Duration::ZERO, REPLAY_SPEED, DT, 40);
        budget.spend(100);
        // 60 ticks of debt: 125 ms at 8x real time before anything is allowed.
        budget.refill(Duration::from_millis(100), REPLAY_SPEED, DT, 40);
        assert_eq!(budget.allowance(), 0);
        budget.refill(Duration::from_millis(200), REPLAY_SPEED, DT, 40);
        assert_eq!(budget.allowance(), 36);
    }

    #[test]
    fn a_replay_every_snapshot_at_a_long_lead_is_thinned() {
        // Snapshots at 60/s, each asking for a 24-tick replay (a 0.4 s lead):
        // 1,440 ticks a second asked, at most ~480 (+ the first bucket) done.
        let mut budget = ReplayBudget::default();
        let mut replayed = 0;
        for snapshot in 0..60u64 {
            budget.refill(
                Duration::from_secs_f64(snapshot as f64 * DT),
                REPLAY_SPEED,
                DT,
                40,
            );
            if budget.allowance() >= 24 {
                budget.spend(24);
                replayed += 24;
            }
        }
        assert!(replayed <= 480 + 40, "{replayed}");
        assert!(replayed >= 400, "{replayed}");
    }
}
