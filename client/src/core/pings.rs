//! Round-trip probes: a `Ping` with a fresh nonce every `ping_interval`, the
//! `Pong` with the same nonce timed against it. The control stream is
//! reliable, so a retransmission only delays an answer (a larger sample,
//! which the time sync's windowed minimum ignores); a probe never answered
//! is forgotten once [`MAX_PINGS`] newer ones wait.

use std::collections::VecDeque;
use std::time::Duration;

/// Probes waiting for an answer.
const MAX_PINGS: usize = 16;

#[derive(Debug)]
pub struct Pings {
    /// Nonces sent and when, oldest first.
    waiting: VecDeque<(u64, Duration)>,
    next_ping: Duration,
    next_nonce: u64,
}

impl Pings {
    /// The first probe is due at `now`.
    pub fn new(now: Duration) -> Self {
        Self {
            waiting: VecDeque::new(),
            next_ping: now,
            next_nonce: 1,
        }
    }

    /// The nonce to send at `now`, when a probe is due (the next one is
    /// `interval` later).
    pub fn due(&mut self, now: Duration, interval: Duration) -> Option<u64> {
        if now < self.next_ping {
            return None;
        }
        self.next_ping = now + interval;
        let nonce = self.next_nonce;
        self.next_nonce += 1;
        self.waiting.push_back((nonce, now));
        while self.waiting.len() > MAX_PINGS {
            self.waiting.pop_front();
        }
        Some(nonce)
    }

    /// The `Pong` for `nonce` arrived at `now`: the round trip, if it answers
    /// a probe still waiting (older unanswered ones are dropped with it).
    pub fn answer(&mut self, now: Duration, nonce: u64) -> Option<Duration> {
        let at = self.waiting.iter().position(|(n, _)| *n == nonce)?;
        let (_, sent) = self.waiting[at];
        self.waiting.drain(..=at);
        Some(now.saturating_sub(sent))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(v: u64) -> Duration {
        Duration::from_millis(v)
    }

    #[test]
    fn a_pong_times_its_ping_and_forgets_older_ones() {
        let mut pings = Pings::new(ms(0));
        let interval = ms(500);
        let first = pings.due(ms(0), interval).expect("due at once");
        assert_eq!(pings.due(ms(499), interval), None);
        let second = pings.due(ms(500), interval).expect("due again");
        assert_eq!(pings.answer(ms(540), second), Some(ms(40)));
        assert_eq!(
            pings.answer(ms(600), first),
            None,
            "dropped with the newer answer"
        );
        assert_eq!(pings.answer(ms(600), 99), None, "never sent");
    }
}
