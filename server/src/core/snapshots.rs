//! Sending snapshots: when one is due, and how each playing client gets it.
//!
//! One is captured every `1 / snapshot_hz` of world time and kept in a ring
//! of baselines ([`SnapshotRing`]). With a budget or an interest radius (the
//! default: both) each client gets its own choice ([`super::selective`]);
//! without either every client gets the whole world, as a delta against the
//! newest snapshot it acknowledged (if still held) or in full, and clients
//! with the same baseline and datagram size share one encoding.

use std::sync::Arc;

use bytes::Bytes;
use quiver_physics::World;
use quiver_protocol::datagram::EncodedSnapshot;

use super::config::ServerConfig;
use super::outbox::Outbox;
use super::selective::{self, Selection};
use super::session::{Phase, Session};
use super::sessions::Sessions;
use super::snapshot::{Frame, Sent, SnapshotLayout, SnapshotRing, Tally};

/// The newest snapshot capture ([`super::ServerCore::latest_snapshot`]).
#[derive(Clone, Copy, Debug)]
pub struct LatestSnapshot<'a> {
    /// Captures made so far (this one included).
    pub sequence: u64,
    pub tick: u64,
    /// The world's time at that tick.
    pub time: f64,
    pub state: &'a quiver_protocol::datagram::SnapshotBody,
}

/// What a client was sent last ([`super::ServerCore::last_sent`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LastSent {
    pub tick: u64,
    pub bodies: usize,
    pub particles: usize,
}

/// The snapshot state of a server: the layout it captures with, the ring of
/// baselines, the interest radius in force and when the next snapshot is
/// due (world time).
#[derive(Debug)]
pub struct Snapshots {
    layout: SnapshotLayout,
    /// Recent snapshots, the baselines of clients' deltas.
    ring: SnapshotRing,
    /// Metres; 0: none.
    interest_radius: f64,
    next_time: f64,
    /// What the newest snapshot's choices went through.
    tally: Tally,
}

impl Snapshots {
    pub fn new(world: &World, interest_radius: f64) -> Self {
        Self {
            layout: SnapshotLayout::of(world),
            ring: SnapshotRing::default(),
            interest_radius,
            next_time: 0.0,
            tally: Tally::default(),
        }
    }

    /// The interest radius in force (m; 0: none).
    pub fn interest_radius(&self) -> f64 {
        self.interest_radius
    }

    /// Whether a snapshot is due at world time `time`; if so, the next one
    /// is `1 / snapshot_hz` later.
    pub fn due(&mut self, time: f64, snapshot_hz: u32) -> bool {
        if time + 1e-9 >= self.next_time {
            self.next_time = time + 1.0 / f64::from(snapshot_hz);
            true
        } else {
            false
        }
    }

    /// Whether each client gets its own choice ([`super::selective`]): with
    /// a budget or an interest radius.
    pub fn selective(&self, config: &ServerConfig) -> bool {
        config.snapshot_budget_bits().is_some() || self.interest_radius > 0.0
    }

    /// The newest capture and how many were made (this one included).
    /// Spectators are shown this, the very state the players were sent.
    pub fn newest(&self) -> Option<(u64, &Frame)> {
        let frame = self.ring.newest()?;
        Some((u64::from(self.ring.sequence()), frame))
    }

    /// The newest capture, as the players were sent it.
    pub fn latest(&self) -> Option<LatestSnapshot<'_>> {
        let (sequence, frame) = self.newest()?;
        Some(LatestSnapshot {
            sequence,
            tick: frame.tick,
            time: frame.time,
            state: &frame.state,
        })
    }

    /// What `session` was sent last: the tick and how many bodies and
    /// particles (everything, when snapshots are not chosen per client).
    pub fn last_sent(&self, session: &Session, config: &ServerConfig) -> Option<LastSent> {
        if session.phase != Phase::Playing {
            return None;
        }
        let (_, newest) = self.newest()?;
        if self.selective(config) {
            let (tick, entities) = session.view.last_sent()?;
            // Entity ids number the bodies first.
            let bodies = entities.partition_point(|&e| newest.is_body(e));
            Some(LastSent {
                tick,
                bodies,
                particles: entities.len() - bodies,
            })
        } else {
            Some(LastSent {
                tick: newest.tick,
                bodies: newest.state.bodies.len(),
                particles: newest.state.particles.len(),
            })
        }
    }

    /// A resumed world at `time`: its first snapshot is due then.
    pub fn resume_at(&mut self, time: f64) {
        self.next_time = time;
    }

    /// Captures `world` at `tick` and queues a snapshot for every playing
    /// client; the capture joins the ring of baselines.
    pub fn send(
        &mut self,
        world: &World,
        tick: u64,
        sessions: &mut Sessions,
        config: &ServerConfig,
        outbox: &mut Outbox,
    ) -> Sent {
        let seq = self.ring.sequence().wrapping_add(1).max(1);
        let frame =
            Arc::new(
                self.layout
                    .capture(world, seq, tick, self.ring.newest().map(|f| &**f)),
            );
        let allowance = config.snapshot_budget_bits();
        let sent = if self.selective(config) {
            let selection = Selection {
                frame: &frame,
                ring: &self.ring,
                layout: &self.layout,
                allowance,
                interest_radius: self.interest_radius,
            };
            selective::send(selection, sessions.playing_mut().collect(), outbox)
        } else {
            send_shared(&frame, &self.ring, sessions, outbox)
        };
        self.ring.push(frame);
        self.tally = sent.tally;
        sent
    }

    /// What the newest snapshot's per-client choices went through, summed
    /// over its clients (for measuring).
    pub fn tally(&self) -> Tally {
        self.tally
    }
}

/// Every playing client gets the whole of `frame`; clients with the same
/// baseline and datagram size share one encoding.
fn send_shared(
    frame: &Frame,
    ring: &SnapshotRing,
    sessions: &mut Sessions,
    outbox: &mut Outbox,
) -> Sent {
    let mut sent = Sent::default();
    let mut encoded: Vec<(usize, u64, EncodedSnapshot, Vec<Bytes>)> = Vec::new();
    for session in sessions.playing_mut() {
        let size = session.max_datagram;
        // Parts after the first are byte-identical for every client with the
        // same baseline and size (the ack travels in part 0): sent as views
        // of one buffer.
        let baseline = ring
            .get(session.ack_snapshot_tick)
            .map(|b| (session.ack_snapshot_tick, &b.state));
        let baseline_tick = baseline.map_or(0, |(t, _)| t);
        let index = match encoded
            .iter()
            .position(|(s, b, _, _)| *s == size && *b == baseline_tick)
        {
            Some(i) => i,
            None => {
                let Ok(snapshot) =
                    EncodedSnapshot::encode(frame.tick, frame.time, &frame.state, baseline, size)
                else {
                    sent.unencodable += 1;
                    continue;
                };
                let common = (1..snapshot.parts.len())
                    .filter_map(|part| snapshot.datagram(part, 0).ok())
                    .map(Bytes::from)
                    .collect();
                encoded.push((size, baseline_tick, snapshot, common));
                encoded.len() - 1
            }
        };
        let (_, _, snapshot, common) = &encoded[index];
        if let Ok(first) = snapshot.datagram(0, session.last_applied) {
            outbox.datagram(session.id, Bytes::from(first));
            sent.datagrams += 1;
            session.snapshot_datagrams += 1;
        }
        for bytes in common {
            outbox.datagram(session.id, bytes.clone());
            sent.datagrams += 1;
            session.snapshot_datagrams += 1;
        }
    }
    sent
}
