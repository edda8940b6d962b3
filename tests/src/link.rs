//! A deterministic simulated network link for sans-IO tests: latency, jitter,
//! loss, duplication and reordering, from a seed, with time advanced by hand
//! (no sockets, no sleeping).

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::time::Duration;

/// What the link does to packets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkConfig {
    /// One-way delay.
    pub latency: Duration,
    /// Each packet's delay varies uniformly by up to ± this.
    pub jitter: Duration,
    /// Probability that a packet is lost.
    pub loss: f64,
    /// Probability that a packet arrives twice.
    pub duplicate: f64,
    /// Probability that a packet is held back by an extra latency (and so
    /// overtaken by later ones).
    pub reorder: f64,
}

impl LinkConfig {
    pub const PERFECT: LinkConfig = LinkConfig {
        latency: Duration::ZERO,
        jitter: Duration::ZERO,
        loss: 0.0,
        duplicate: 0.0,
        reorder: 0.0,
    };

    /// A link with `rtt / 2` each way and nothing else.
    pub fn with_rtt(rtt: Duration) -> Self {
        Self {
            latency: rtt / 2,
            ..Self::PERFECT
        }
    }
}

/// The seeded generator (SplitMix64) shared with the bots.
pub use quiver_physics::rng::SplitMix64 as Rng;

/// An unreliable datagram link in one direction.
#[derive(Debug)]
pub struct Link {
    config: LinkConfig,
    rng: Rng,
    queue: BinaryHeap<Reverse<(Duration, u64, Vec<u8>)>>,
    sent: u64,
    pub dropped: u64,
    /// Bytes handed to `send` (lost ones included): what the sender spent.
    pub bytes_sent: u64,
}

impl Link {
    pub fn new(config: LinkConfig, seed: u64) -> Self {
        Self {
            config,
            rng: Rng::new(seed),
            queue: BinaryHeap::new(),
            sent: 0,
            dropped: 0,
            bytes_sent: 0,
        }
    }

    pub fn set_config(&mut self, config: LinkConfig) {
        self.config = config;
    }

    fn delay(&mut self) -> Duration {
        let jitter = self.config.jitter.as_secs_f64() * (2.0 * self.rng.unit() - 1.0);
        let mut delay = (self.config.latency.as_secs_f64() + jitter).max(0.0);
        if self.rng.unit() < self.config.reorder {
            delay += self.config.latency.as_secs_f64().max(0.005);
        }
        Duration::from_secs_f64(delay)
    }

    pub fn send(&mut self, now: Duration, packet: Vec<u8>) {
        self.sent += 1;
        self.bytes_sent += packet.len() as u64;
        if self.rng.unit() < self.config.loss {
            self.dropped += 1;
            return;
        }
        if self.rng.unit() < self.config.duplicate {
            let at = now + self.delay();
            self.queue
                .push(Reverse((at, self.sent * 2 + 1, packet.clone())));
        }
        let at = now + self.delay();
        self.queue.push(Reverse((at, self.sent * 2, packet)));
    }

    /// Every packet due by `now`, in arrival order.
    pub fn receive(&mut self, now: Duration) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        while let Some(Reverse((at, _, _))) = self.queue.peek() {
            if *at > now {
                break;
            }
            if let Some(Reverse((_, _, packet))) = self.queue.pop() {
                out.push(packet);
            }
        }
        out
    }

    pub fn in_flight(&self) -> usize {
        self.queue.len()
    }
}

/// A reliable, ordered byte stream in one direction (a QUIC stream): every
/// chunk arrives, in order, after the latency (jitter never reorders it).
#[derive(Debug)]
pub struct StreamLink {
    latency: Duration,
    queue: std::collections::VecDeque<(Duration, Vec<u8>)>,
    last: Duration,
}

impl StreamLink {
    pub fn new(latency: Duration) -> Self {
        Self {
            latency,
            queue: Default::default(),
            last: Duration::ZERO,
        }
    }

    pub fn send(&mut self, now: Duration, bytes: Vec<u8>) {
        let at = (now + self.latency).max(self.last);
        self.last = at;
        self.queue.push_back((at, bytes));
    }

    pub fn receive(&mut self, now: Duration) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        while self.queue.front().is_some_and(|(at, _)| *at <= now) {
            if let Some((_, bytes)) = self.queue.pop_front() {
                out.push(bytes);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loss_and_latency_are_as_configured_and_seeded() {
        let config = LinkConfig {
            latency: Duration::from_millis(50),
            jitter: Duration::from_millis(10),
            loss: 0.1,
            duplicate: 0.0,
            reorder: 0.0,
        };
        let run = || {
            let mut link = Link::new(config, 7);
            for i in 0..10_000u32 {
                link.send(Duration::ZERO, i.to_le_bytes().to_vec());
            }
            assert!(link.receive(Duration::from_millis(39)).is_empty());
            link.receive(Duration::from_millis(61))
        };
        let delivered = run();
        let rate = delivered.len() as f64 / 10_000.0;
        assert!((rate - 0.9).abs() < 0.02, "{rate}");
        assert_eq!(delivered, run(), "same seed, same packets");
    }
}
