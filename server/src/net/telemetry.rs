//! What the tick loop publishes for readers outside it: the HTTP endpoint's
//! health, readiness and metrics, and any route added to it later.
//!
//! After each tick the driver copies a few numbers ([`Published`]) into a
//! `watch` channel and observes the tick's duration into a histogram.
//! Readers take the latest copy and never touch the core, so a slow or stuck
//! reader cannot hold up a tick: publishing costs the tick one copy of
//! [`Published`] under a lock that readers hold only to copy it out. A
//! reader that wants every tick awaits [`Telemetry::subscribe`]'s `changed()`.
//! The core's events (joins, leaves, rate changes) go out on a broadcast
//! channel ([`Telemetry::events`]): a reader that falls behind loses the
//! oldest, the loop never waits.

use std::sync::Arc;
use std::time::{Duration, Instant};

use prometheus_client::metrics::histogram::{Histogram, exponential_buckets};
use tokio::sync::{broadcast, watch};

use crate::core::{Counters, ServerCore, ServerEvent, SleepCounts};

/// Events kept for a reader that falls behind.
const EVENTS_KEPT: usize = 1024;

/// How long the tick loop may go without a step and still count as alive
/// (or two tick periods, when the tick rate is below 2 Hz).
pub const ALIVE_WITHIN: Duration = Duration::from_secs(1);

/// The core's snapshot datagrams as the driver handled them, so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SentCounts {
    /// Handed to QUIC, and their bytes.
    pub datagrams: u64,
    pub bytes: u64,
    /// Not queued: the connection's datagram queue had not emptied for
    /// a while (`backlog.rs`).
    pub backlogged: u64,
}

/// The tick loop's state as of its last tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Published {
    pub tick: u64,
    pub tick_hz: u32,
    pub players: usize,
    /// Open connections, players among them.
    pub connections: usize,
    pub max_clients: usize,
    pub counters: Counters,
    /// The world's particles awake and asleep after the tick.
    pub sleep: SleepCounts,
    /// What the driver did with the core's snapshot datagrams.
    pub sent: SentCounts,
    /// When the tick loop last ran.
    pub last_tick: Instant,
    /// Listening and taking new players (false before the loop runs and
    /// once it shuts down).
    pub accepting: bool,
}

impl Published {
    /// Nothing run yet, as of `now`.
    pub fn idle(max_clients: usize, now: Instant) -> Self {
        Self {
            tick: 0,
            tick_hz: 0,
            players: 0,
            connections: 0,
            max_clients,
            counters: Counters::default(),
            sleep: SleepCounts::default(),
            sent: SentCounts::default(),
            last_tick: now,
            accepting: false,
        }
    }

    /// The tick loop ran within [`ALIVE_WITHIN`] (or two tick periods) of `now`.
    pub fn alive(&self, now: Instant) -> bool {
        let period = Duration::from_secs(2) / self.tick_hz.max(1);
        now.saturating_duration_since(self.last_tick) <= ALIVE_WITHIN.max(period)
    }

    /// Accepting, with room for another player.
    pub fn ready(&self) -> bool {
        self.accepting && self.players < self.max_clients
    }
}

/// The publishing side (the driver) and the reading side share this.
#[derive(Clone, Debug)]
pub struct Telemetry {
    published: Arc<watch::Sender<Published>>,
    tick_seconds: Histogram,
    started: Instant,
    events: broadcast::Sender<ServerEvent>,
}

impl Telemetry {
    pub fn new(max_clients: usize) -> Self {
        let started = Instant::now();
        let (published, _) = watch::channel(Published::idle(max_clients, started));
        Self {
            published: Arc::new(published),
            // 50 µs to about 100 ms, doubling.
            tick_seconds: Histogram::new(exponential_buckets(50e-6, 2.0, 12)),
            started,
            events: broadcast::channel(EVENTS_KEPT).0,
        }
    }

    /// Copies the core's state out after a tick.
    pub fn publish(&self, core: &ServerCore, connections: usize, sent: SentCounts) {
        let now = Instant::now();
        self.published.send_replace(Published {
            tick: core.tick_count(),
            tick_hz: core.tick_hz(),
            players: core.players(),
            connections,
            max_clients: core.max_clients(),
            counters: core.counters(),
            sleep: core.sleep_counts(),
            sent,
            last_tick: now,
            accepting: true,
        });
    }

    /// Hands `event` to whoever follows the events (none: dropped).
    pub fn event(&self, event: &ServerEvent) {
        if self.events.receiver_count() > 0 {
            let _ = self.events.send(event.clone());
        }
    }

    /// The core's events from now on.
    pub fn events(&self) -> broadcast::Receiver<ServerEvent> {
        self.events.subscribe()
    }

    /// Completes once the server had players and then none for `empty`
    /// (`--exit-when-empty`): the match is over.
    pub async fn emptied(&self, empty: Duration) {
        let mut published = self.subscribe();
        // Joins are counted rather than players watched: the channel keeps
        // only the newest copy, so a player who joined and left between two
        // looks would otherwise never have been seen.
        let Ok(mut joins) = published
            .wait_for(|p| p.counters.joins > 0)
            .await
            .map(|p| p.counters.joins)
        else {
            return std::future::pending().await;
        };
        loop {
            if published.wait_for(|p| p.players == 0).await.is_err() {
                return std::future::pending().await;
            }
            let seen = joins;
            let back = published.wait_for(|p| p.players > 0 || p.counters.joins > seen);
            match tokio::time::timeout(empty, back).await {
                Err(_) => return,
                Ok(Err(_)) => return std::future::pending().await,
                Ok(Ok(p)) => joins = p.counters.joins,
            }
        }
    }

    /// The loop stopped taking players (shutdown).
    pub fn stop_accepting(&self) {
        self.published.send_modify(|p| p.accepting = false);
    }

    /// One `tick` call's duration.
    pub fn observe_tick(&self, elapsed: Duration) {
        self.tick_seconds.observe(elapsed.as_secs_f64());
    }

    /// The latest state.
    pub fn latest(&self) -> Published {
        *self.published.borrow()
    }

    /// A receiver woken at every tick.
    pub fn subscribe(&self) -> watch::Receiver<Published> {
        self.published.subscribe()
    }

    /// The tick-duration histogram (shared, for the metrics registry).
    pub fn tick_seconds(&self) -> Histogram {
        self.tick_seconds.clone()
    }

    /// When this server started (the process's uptime for metrics).
    pub fn started(&self) -> Instant {
        self.started
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alive_means_a_tick_within_a_second_or_two_periods() {
        let start = Instant::now();
        let mut p = Published::idle(4, start);
        p.tick_hz = 60;
        assert!(p.alive(start + Duration::from_millis(900)));
        assert!(!p.alive(start + Duration::from_millis(1100)));
        p.tick_hz = 1;
        assert!(p.alive(start + Duration::from_millis(1900)));
        assert!(!p.alive(start + Duration::from_millis(2100)));
    }

    #[test]
    fn ready_means_accepting_with_room() {
        let mut p = Published::idle(2, Instant::now());
        assert!(!p.ready());
        p.accepting = true;
        assert!(p.ready());
        p.players = 2;
        assert!(!p.ready());
    }
}
