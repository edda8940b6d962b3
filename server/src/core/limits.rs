//! Per-connection budgets, each a token bucket refilled at its rate and
//! holding [`BURST_SECS`] of it: input datagrams per second, bytes per second
//! (stream and datagrams together) and malformed datagrams per second. A
//! connection that empties a bucket is closed with the reason.

use std::time::Duration;

/// Seconds of traffic at the full rate a bucket holds, so that a burst (a
/// network hiccup delivering queued datagrams together) is not a flood.
pub const BURST_SECS: f64 = 2.0;

/// The rates an operator may set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RateLimits {
    /// Input datagrams per second (a client sends one per tick).
    pub inputs_per_sec: u32,
    /// Bytes per second from the client, stream and datagrams.
    pub bytes_per_sec: u32,
    /// Datagrams that fail to decode, per second.
    pub malformed_per_sec: u32,
}

impl Default for RateLimits {
    /// Four times what a 60 Hz client sends (about 60 datagrams of at most
    /// 250 bytes a second), and a few malformed datagrams a second.
    fn default() -> Self {
        Self {
            inputs_per_sec: 240,
            bytes_per_sec: 64 * 1024,
            malformed_per_sec: 4,
        }
    }
}

/// Which budget a connection overran; its text is the close reason.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Overrun {
    #[error("flooding: more than {0} input datagrams per second")]
    Inputs(u32),
    #[error("flooding: more than {0} bytes per second")]
    Bytes(u32),
    #[error("sending garbage: more than {0} malformed datagrams per second")]
    Malformed(u32),
}

/// A token bucket.
#[derive(Clone, Debug)]
struct Bucket {
    rate: f64,
    capacity: f64,
    level: f64,
    last: Duration,
}

impl Bucket {
    fn new(rate: u32, now: Duration) -> Self {
        let rate = f64::from(rate);
        let capacity = (rate * BURST_SECS).max(1.0);
        Self {
            rate,
            capacity,
            level: capacity,
            last: now,
        }
    }

    /// Takes `amount` if the bucket holds it (after refilling up to `now`).
    fn take(&mut self, now: Duration, amount: f64) -> bool {
        let elapsed = now.saturating_sub(self.last).as_secs_f64();
        self.last = self.last.max(now);
        self.level = (self.level + elapsed * self.rate).min(self.capacity);
        if self.level >= amount {
            self.level -= amount;
            true
        } else {
            false
        }
    }
}

/// One connection's buckets.
#[derive(Clone, Debug)]
pub struct SessionLimits {
    limits: RateLimits,
    inputs: Bucket,
    bytes: Bucket,
    malformed: Bucket,
}

impl SessionLimits {
    pub fn new(limits: RateLimits, now: Duration) -> Self {
        Self {
            limits,
            inputs: Bucket::new(limits.inputs_per_sec, now),
            bytes: Bucket::new(limits.bytes_per_sec, now),
            malformed: Bucket::new(limits.malformed_per_sec, now),
        }
    }

    /// A datagram of `len` bytes arrived.
    pub fn datagram(&mut self, now: Duration, len: usize) -> Result<(), Overrun> {
        self.stream(now, len)?;
        if !self.inputs.take(now, 1.0) {
            return Err(Overrun::Inputs(self.limits.inputs_per_sec));
        }
        Ok(())
    }

    /// `len` bytes of the control stream arrived.
    pub fn stream(&mut self, now: Duration, len: usize) -> Result<(), Overrun> {
        if !self.bytes.take(now, len as f64) {
            return Err(Overrun::Bytes(self.limits.bytes_per_sec));
        }
        Ok(())
    }

    /// A datagram failed to decode.
    pub fn malformed(&mut self, now: Duration) -> Result<(), Overrun> {
        if !self.malformed.take(now, 1.0) {
            return Err(Overrun::Malformed(self.limits.malformed_per_sec));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    #[test]
    fn a_steady_client_at_the_rate_is_never_refused() {
        let limits = RateLimits {
            inputs_per_sec: 63,
            bytes_per_sec: 63 * 250,
            malformed_per_sec: 1,
        };
        let mut session = SessionLimits::new(limits, ms(0));
        // A full burst at the start, then 60 s at 60 a second: 95% of the rate.
        for _ in 0..126 {
            session.datagram(ms(0), 250).expect("the burst is allowed");
        }
        for i in 1..=3600u64 {
            let now = Duration::from_secs_f64(i as f64 / 60.0);
            session.datagram(now, 250).expect("under the rate");
        }
        assert!(session.datagram(Duration::from_secs(60), 250).is_ok());
        let flood = (0..200).map(|_| session.datagram(Duration::from_secs(60), 250));
        assert!(
            flood.into_iter().any(|r| r.is_err()),
            "a burst beyond the bucket is refused"
        );
    }

    #[test]
    fn a_flood_empties_the_bucket_and_says_which() {
        let mut session = SessionLimits::new(RateLimits::default(), ms(0));
        let refused = (0..1000)
            .map(|_| session.datagram(ms(10), 10))
            .find_map(Result::err);
        assert_eq!(refused, Some(Overrun::Inputs(240)));
        let mut session = SessionLimits::new(RateLimits::default(), ms(0));
        assert_eq!(
            session.stream(ms(0), 200 * 1024),
            Err(Overrun::Bytes(64 * 1024))
        );
        let mut session = SessionLimits::new(RateLimits::default(), ms(0));
        let garbage = (0..100)
            .map(|_| session.malformed(ms(0)))
            .position(|r| r.is_err());
        assert_eq!(garbage, Some(8), "a burst of 2 s at 4 per second");
    }

    #[test]
    fn time_going_backwards_refills_nothing() {
        let mut bucket = Bucket::new(10, ms(1000));
        for _ in 0..20 {
            assert!(bucket.take(ms(1000), 1.0));
        }
        assert!(!bucket.take(ms(0), 1.0));
        assert!(bucket.take(ms(1100), 1.0));
    }
}
