//! The spectator feed's shared half: what the driver publishes after a tick
//! and what every spectator's connection ([`super::live`]) reads.
//!
//! The driver hands over the newest capture of a snapshot period's first
//! tick, the state the players served on that tick were sent, so spectators
//! get frames at the snapshot rate however the players are spread over the
//! period's ticks (an `Arc`, no copy), through a `watch` channel: one slot, always the
//! newest. A spectator that is slow to take it finds a newer one there, so
//! frames are dropped, never queued, and the tick never waits on anyone. A
//! frame is encoded once, by the first spectator that sends it, off the
//! driver's task; the overlay's numbers likewise travel as plain data and
//! are turned into JSON by each spectator. With no spectator connected the
//! driver publishes nothing at all.

use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Duration;

use bytes::Bytes;
use quiver_protocol::datagram::SnapshotBody;
use quiver_view::{ViewScene, frame};
use serde::Serialize;
use tokio::sync::{Semaphore, watch};

use crate::core::{ClientId, ServerCore};

/// Spectators at once unless `--max-spectators` says otherwise.
pub const DEFAULT_MAX_SPECTATORS: usize = 8;
/// How often the overlay's numbers are published (wall time).
pub const STATS_EVERY: Duration = Duration::from_millis(500);
/// Tick-rate changes the overlay lists, newest last.
const CORRECTIONS_KEPT: usize = 10;

/// One published capture, encoded on first use.
#[derive(Debug)]
pub struct LiveFrame {
    pub sequence: u32,
    pub tick: u64,
    pub time: f64,
    state: Arc<SnapshotBody>,
    encoded: OnceLock<Bytes>,
}

impl LiveFrame {
    pub fn new(sequence: u32, tick: u64, time: f64, state: Arc<SnapshotBody>) -> Self {
        Self {
            sequence,
            tick,
            time,
            state,
            encoded: OnceLock::new(),
        }
    }

    /// The frame's bytes ([`quiver_view::frame`]), encoded by the first caller.
    pub fn bytes(&self) -> Bytes {
        self.encoded
            .get_or_init(|| {
                Bytes::from(frame::encode(
                    self.sequence,
                    self.tick,
                    self.time,
                    &self.state,
                ))
            })
            .clone()
    }
}

/// One player as the overlay lists it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlayerStat {
    pub client: ClientId,
    pub name: String,
    pub avatar: u32,
    /// Snapshot datagram bytes sent to it over the last period, in kbit/s.
    pub kbps: f64,
}

/// A change of the tick rate: from that tick on the world steps with `dt`,
/// every velocity kept by the dt-change correction.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Correction {
    pub tick: u64,
    pub from_hz: u32,
    pub to_hz: u32,
    pub dt: f64,
}

/// A followed player's interest radius and what it was sent last.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Followed {
    pub client: ClientId,
    pub name: String,
    pub avatar: u32,
    pub interest_radius: f64,
    pub last_sent: Option<LastSentStat>,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LastSentStat {
    pub tick: u64,
    pub bodies: usize,
    pub particles: usize,
}

/// The overlay's numbers at one moment.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LiveStats {
    pub tick: u64,
    pub tick_hz: u32,
    pub snapshot_hz: u32,
    pub tick_ms_p50: f64,
    pub tick_ms_p99: f64,
    pub players: Vec<PlayerStat>,
    pub corrections: Vec<Correction>,
    pub followed: HashMap<ClientId, Followed>,
    pub spectators: usize,
}

#[derive(Serialize)]
struct StatsMessage<'a> {
    r#type: &'static str,
    tick: u64,
    tick_hz: u32,
    snapshot_hz: u32,
    tick_ms_p50: f64,
    tick_ms_p99: f64,
    players: &'a [PlayerStat],
    corrections: &'a [Correction],
    followed: Option<&'a Followed>,
    spectators: usize,
}

impl LiveStats {
    /// The `stats` message for a spectator following `follow`.
    pub fn to_json(&self, follow: Option<ClientId>) -> String {
        let message = StatsMessage {
            r#type: "stats",
            tick: self.tick,
            tick_hz: self.tick_hz,
            snapshot_hz: self.snapshot_hz,
            tick_ms_p50: self.tick_ms_p50,
            tick_ms_p99: self.tick_ms_p99,
            players: &self.players,
            corrections: &self.corrections,
            followed: follow.and_then(|c| self.followed.get(&c)),
            spectators: self.spectators,
        };
        serde_json::to_string(&message).unwrap_or_default()
    }
}

/// Counts kept for `status` and the tests.
#[derive(Debug, Default)]
pub struct FeedCounters {
    pub admitted: AtomicU64,
    pub refused: AtomicU64,
    pub frames_sent: AtomicU64,
    pub frames_dropped: AtomicU64,
    pub bad_messages: AtomicU64,
    pub stalled: AtomicU64,
}

/// The feed: cheap to clone, shared by the driver and every spectator.
#[derive(Clone, Debug)]
pub struct Feed {
    inner: Arc<FeedInner>,
}

#[derive(Debug)]
struct FeedInner {
    /// The `scene` message every spectator is sent first.
    hello: String,
    snapshot_hz: u32,
    frames: watch::Sender<Option<Arc<LiveFrame>>>,
    stats: watch::Sender<Option<Arc<LiveStats>>>,
    permits: Arc<Semaphore>,
    max_spectators: usize,
    /// Who each spectator follows (spectator id → client).
    follows: Mutex<HashMap<u64, ClientId>>,
    next_spectator: AtomicU64,
    counters: FeedCounters,
}

#[derive(Serialize)]
struct Hello<'a> {
    r#type: &'static str,
    tick_hz: u32,
    snapshot_hz: u32,
    max_rate: u32,
    scene: &'a ViewScene,
}

impl Feed {
    /// A feed of `core`'s world (the scene called `name`), for at most
    /// `max_spectators` at once.
    pub fn new(core: &ServerCore, name: &str, max_spectators: usize) -> Self {
        let avatars = core.avatar_particles();
        let range = match (avatars.first(), avatars.last()) {
            (Some(first), Some(last)) => first.0..last.0 + 1,
            _ => 0..0,
        };
        let scene = ViewScene::of(core.world(), name, range);
        let hello = serde_json::to_string(&Hello {
            r#type: "scene",
            tick_hz: core.tick_hz(),
            snapshot_hz: core.snapshot_hz(),
            max_rate: core.snapshot_hz(),
            scene: &scene,
        })
        .unwrap_or_default();
        Self {
            inner: Arc::new(FeedInner {
                hello,
                snapshot_hz: core.snapshot_hz(),
                frames: watch::channel(None).0,
                stats: watch::channel(None).0,
                permits: Arc::new(Semaphore::new(max_spectators)),
                max_spectators,
                follows: Mutex::new(HashMap::new()),
                next_spectator: AtomicU64::new(0),
                counters: FeedCounters::default(),
            }),
        }
    }

    pub fn hello(&self) -> &str {
        &self.inner.hello
    }

    pub fn snapshot_hz(&self) -> u32 {
        self.inner.snapshot_hz
    }

    pub fn max_spectators(&self) -> usize {
        self.inner.max_spectators
    }

    pub fn counters(&self) -> &FeedCounters {
        &self.inner.counters
    }

    /// Spectators connected now.
    pub fn spectators(&self) -> usize {
        self.inner.max_spectators - self.inner.permits.available_permits()
    }

    /// A place among the spectators, if one is free.
    pub fn admit(&self) -> Option<tokio::sync::OwnedSemaphorePermit> {
        match Arc::clone(&self.inner.permits).try_acquire_owned() {
            Ok(permit) => {
                self.inner.counters.admitted.fetch_add(1, Ordering::Relaxed);
                Some(permit)
            }
            Err(_) => {
                self.inner.counters.refused.fetch_add(1, Ordering::Relaxed);
                None
            }
        }
    }

    pub fn next_spectator_id(&self) -> u64 {
        self.inner.next_spectator.fetch_add(1, Ordering::Relaxed)
    }

    pub fn frames(&self) -> watch::Receiver<Option<Arc<LiveFrame>>> {
        self.inner.frames.subscribe()
    }

    pub fn stats(&self) -> watch::Receiver<Option<Arc<LiveStats>>> {
        self.inner.stats.subscribe()
    }

    /// Spectator `id` follows `client` (or no one).
    pub fn follow(&self, id: u64, client: Option<ClientId>) {
        if let Ok(mut follows) = self.inner.follows.lock() {
            match client {
                Some(c) => follows.insert(id, c),
                None => follows.remove(&id),
            };
        }
    }

    /// Whether anyone watches: with no receiver the driver skips the work.
    pub fn is_watched(&self) -> bool {
        self.inner.frames.receiver_count() > 0
    }

    /// Publishes `frame`, replacing any frame not yet taken.
    pub fn publish_frame(&self, frame: LiveFrame) {
        self.inner.frames.send_replace(Some(Arc::new(frame)));
    }

    pub fn publish_stats(&self, stats: LiveStats) {
        self.inner.stats.send_replace(Some(Arc::new(stats)));
    }

    /// The clients someone follows now (never waits: a spectator holding
    /// the lock makes this period's answer empty).
    pub fn followed_clients(&self) -> Vec<ClientId> {
        match self.inner.follows.try_lock() {
            Ok(follows) => {
                let mut clients: Vec<ClientId> = follows.values().copied().collect();
                clients.sort_unstable();
                clients.dedup();
                clients
            }
            Err(_) => Vec::new(),
        }
    }
}

/// The driver's side: what it last published, and the bytes each client was
/// sent since the last stats.
#[derive(Debug)]
pub struct Publisher {
    feed: Feed,
    published: u64,
    tick_hz: u32,
    corrections: VecDeque<Correction>,
    bytes: HashMap<ClientId, u64>,
    stats_due: std::time::Instant,
    period_start: std::time::Instant,
}

impl Publisher {
    pub fn new(feed: Feed, core: &ServerCore) -> Self {
        let now = std::time::Instant::now();
        Self {
            feed,
            published: 0,
            tick_hz: core.tick_hz(),
            corrections: VecDeque::new(),
            bytes: HashMap::new(),
            stats_due: now,
            period_start: now,
        }
    }

    pub fn feed(&self) -> &Feed {
        &self.feed
    }

    /// `bytes` of snapshot datagram went to `client`.
    pub fn sent(&mut self, client: ClientId, bytes: usize) {
        if self.feed.is_watched() {
            *self.bytes.entry(client).or_default() += bytes as u64;
        }
    }

    /// After a tick: a new capture to publish, a tick-rate change to note,
    /// the stats when due. Costs a comparison or two when nobody watches.
    pub fn after_tick(&mut self, core: &ServerCore) {
        let hz = core.tick_hz();
        if hz != self.tick_hz {
            self.corrections.push_back(Correction {
                tick: core.tick_count(),
                from_hz: self.tick_hz,
                to_hz: hz,
                dt: core.world().dt(),
            });
            while self.corrections.len() > CORRECTIONS_KEPT {
                self.corrections.pop_front();
            }
            self.tick_hz = hz;
        }
        if !self.feed.is_watched() {
            self.bytes.clear();
            return;
        }
        if let Some(latest) = core.latest_snapshot()
            && latest.sequence != self.published
        {
            self.published = latest.sequence;
            self.feed.publish_frame(LiveFrame::new(
                latest.sequence as u32,
                latest.tick,
                latest.time,
                Arc::new(latest.state.clone()),
            ));
        }
        let now = std::time::Instant::now();
        if now >= self.stats_due {
            self.stats_due = now + STATS_EVERY;
            let stats = self.stats(core, now);
            self.feed.publish_stats(stats);
        }
    }

    fn stats(&mut self, core: &ServerCore, now: std::time::Instant) -> LiveStats {
        let seconds = now
            .duration_since(self.period_start)
            .as_secs_f64()
            .max(1e-3);
        self.period_start = now;
        let mut players: Vec<PlayerStat> = core
            .clients()
            .filter_map(|client| {
                let session = core.session(client)?;
                let avatar = session.avatar?;
                let bytes = self.bytes.get(&client).copied().unwrap_or(0);
                Some(PlayerStat {
                    client,
                    name: session.name.clone(),
                    avatar: avatar.0,
                    kbps: bytes as f64 * 8.0 / 1000.0 / seconds,
                })
            })
            .collect();
        players.sort_unstable_by_key(|p| p.client);
        self.bytes.clear();
        let followed = self
            .feed
            .followed_clients()
            .into_iter()
            .filter_map(|client| {
                let player = players.iter().find(|p| p.client == client)?;
                let last_sent = core.last_sent(client).map(|l| LastSentStat {
                    tick: l.tick,
                    bodies: l.bodies,
                    particles: l.particles,
                });
                Some((
                    client,
                    Followed {
                        client,
                        name: player.name.clone(),
                        avatar: player.avatar,
                        interest_radius: core.interest_radius(),
                        last_sent,
                    },
                ))
            })
            .collect();
        let ms = core.tick_ms_total();
        LiveStats {
            tick: core.tick_count(),
            tick_hz: core.tick_hz(),
            snapshot_hz: core.snapshot_hz(),
            tick_ms_p50: ms.quantile(0.5),
            tick_ms_p99: ms.quantile(0.99),
            players,
            corrections: self.corrections.iter().copied().collect(),
            followed,
            spectators: self.feed.spectators(),
        }
    }
}
