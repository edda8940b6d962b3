//! Sending snapshots: whose turn it is on each tick, and how each playing
//! client gets its snapshot.
//!
//! Each client is sent one snapshot per period (`1 / snapshot_hz`), on its
//! own tick of the period ([`super::stagger`]), of the world at that tick:
//! a tick that serves anyone makes a capture, which joins the ring of
//! baselines ([`SnapshotRing`], held over the same span of world time
//! whatever the ticks per period). With a budget or an interest radius (the
//! default: both) each client gets its own choice ([`super::selective`]),
//! the tick's capture, state bits and interest grid shared by the clients
//! it serves, its deltas written against the capture one period before
//! (what those clients acknowledged, on a fast link). Without either, every
//! client gets the whole world on the period's first tick, not staggered:
//! that path's cost is the encodings, one per baseline and datagram size
//! shared by every client that has them, and spreading the clients over
//! the ticks would make one per tick instead of one per period. A capture
//! is made on every period's first tick even when it serves nobody: that
//! is what spectators are shown ([`Snapshots::latest`]), at the snapshot
//! rate.
//!
//! A client not heard from for [`QUIET_AFTER`] (a playing client sends its
//! inputs at the snapshot rate) is sent a snapshot only every
//! [`PROBE_PERIODS`] periods until it is heard again. Its link has stalled
//! (a blackout, a congestion window collapsed by loss) or the client has:
//! what is sent meanwhile waits in its connection's queue and arrives, all
//! at once, ahead of the current state when the link comes back. At the
//! full rate a 3 s blackout delivered 1.5 to 2 s of old snapshots first,
//! which the client's clock sync read as seconds of jitter. The probes
//! keep the link tested, so it is heard again as soon as it works.

use std::sync::Arc;
use std::time::Duration;

use bytes::Bytes;
use quiver_physics::World;
use quiver_protocol::datagram::EncodedSnapshot;

use super::config::ServerConfig;
use super::outbox::Outbox;
use super::selective::{self, Selection};
use super::session::{Phase, Session};
use super::sessions::Sessions;
use super::snapshot::{BASELINE_PERIODS, Frame, Sent, SnapshotLayout, SnapshotRing, Tally};
use super::stagger::{Stagger, Turn};

/// Silence (no input, no control message) after which a client is quiet.
/// Inputs come at the snapshot rate: at 30 Hz this is 15 of them lost in
/// a row.
pub const QUIET_AFTER: Duration = Duration::from_millis(500);
/// A quiet client is sent the snapshot of one period in this many.
pub const PROBE_PERIODS: u32 = 8;

/// Whether `session` is sent its snapshot of period `round`.
fn is_sent(session: &Session, round: u32) -> bool {
    !session.quiet || round.is_multiple_of(PROBE_PERIODS)
}

/// The newest capture of a period's first tick
/// ([`super::ServerCore::latest_snapshot`]).
#[derive(Clone, Copy, Debug)]
pub struct LatestSnapshot<'a> {
    /// Periods' first captures made so far (this one included).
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
/// baselines, the interest radius in force and the schedule of turns.
#[derive(Debug)]
pub struct Snapshots {
    layout: SnapshotLayout,
    /// Recent captures, the baselines of clients' deltas.
    ring: SnapshotRing,
    /// Metres; 0: none.
    interest_radius: f64,
    stagger: Stagger,
    /// The newest capture of a period's first tick, and how many were made.
    shown: Option<(u64, Arc<Frame>)>,
    /// What the newest capture's choices went through.
    tally: Tally,
}

impl Snapshots {
    pub fn new(world: &World, interest_radius: f64) -> Self {
        Self {
            layout: SnapshotLayout::of(world),
            ring: SnapshotRing::default(),
            interest_radius,
            stagger: Stagger::default(),
            shown: None,
            tally: Tally::default(),
        }
    }

    /// The interest radius in force (m; 0: none).
    pub fn interest_radius(&self) -> f64 {
        self.interest_radius
    }

    /// Whether each client gets its own choice ([`super::selective`]): with
    /// a budget or an interest radius.
    pub fn selective(&self, config: &ServerConfig) -> bool {
        config.snapshot_budget_bits().is_some() || self.interest_radius > 0.0
    }

    /// The newest capture of a period's first tick and how many were made
    /// (this one included): spectators are shown these, at the snapshot
    /// rate, each the very state the players served on that tick were sent.
    pub fn latest(&self) -> Option<LatestSnapshot<'_>> {
        let (sequence, frame) = self.shown.as_ref()?;
        Some(LatestSnapshot {
            sequence: *sequence,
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
        let newest = self.ring.newest()?;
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

    /// A resumed world: its first snapshots are due on the next step.
    pub fn resume(&mut self) {
        self.stagger.restart();
    }

    /// After the step to `tick` (at `tick_hz`): captures `world` if the
    /// tick serves anyone or starts a period, and queues the snapshot of
    /// every playing client whose turn it is; the capture joins the ring of
    /// baselines.
    pub fn after_step(
        &mut self,
        world: &World,
        tick: u64,
        tick_hz: u32,
        sessions: &mut Sessions,
        config: &ServerConfig,
        outbox: &mut Outbox,
    ) -> Sent {
        let selective = self.selective(config);
        let turn = self
            .stagger
            .next_turn(tick_hz, config.snapshot_hz, sessions, selective);
        if turn.clients == 0 && !turn.starts_period() {
            return Sent::default();
        }
        let seq = self.ring.sequence().wrapping_add(1).max(1);
        let mut frame = self
            .layout
            .capture(world, seq, tick, self.ring.newest().map(|f| &**f));
        frame.round = turn.round;
        let frame = Arc::new(frame);
        let sent = if turn.clients == 0 {
            Sent::default()
        } else if selective {
            self.send_selective(&frame, turn, sessions, config, outbox)
        } else {
            send_shared(&frame, turn.round, &self.ring, sessions, outbox)
        };
        if turn.starts_period() {
            let shown = self.shown.as_ref().map_or(0, |(n, _)| *n) + 1;
            self.shown = Some((shown, Arc::clone(&frame)));
        }
        let span = f64::from(BASELINE_PERIODS) / f64::from(config.snapshot_hz.max(1));
        self.ring.push(frame, span);
        self.tally = sent.tally;
        sent
    }

    /// Each client on `turn`'s phase gets its own choice of `frame`, with
    /// deltas against the capture one period before, the one those
    /// clients were sent last (the newest capture when that one is gone).
    fn send_selective(
        &self,
        frame: &Frame,
        turn: Turn,
        sessions: &mut Sessions,
        config: &ServerConfig,
        outbox: &mut Outbox,
    ) -> Sent {
        let previous = self
            .ring
            .get(frame.tick.saturating_sub(u64::from(turn.ticks)))
            .or_else(|| self.ring.newest())
            .map(|f| &**f);
        let selection = Selection {
            frame,
            previous,
            ring: &self.ring,
            layout: &self.layout,
            allowance: config.snapshot_budget_bits(),
            interest_radius: self.interest_radius,
        };
        let phase = Some(turn.phase);
        let served = sessions
            .playing_mut()
            .filter(|s| s.snapshot_phase == phase && is_sent(s, turn.round))
            .collect();
        selective::send(selection, served, outbox)
    }

    /// What the newest capture's per-client choices went through, summed
    /// over the clients it served (for measuring).
    pub fn tally(&self) -> Tally {
        self.tally
    }
}

/// Every playing client gets the whole of `frame` (on the first tick of
/// period `round`); clients with the same baseline and datagram size share
/// one encoding.
fn send_shared(
    frame: &Frame,
    round: u32,
    ring: &SnapshotRing,
    sessions: &mut Sessions,
    outbox: &mut Outbox,
) -> Sent {
    let mut sent = Sent::default();
    let mut encoded: Vec<(usize, u64, EncodedSnapshot, Vec<Bytes>)> = Vec::new();
    for session in sessions.playing_mut().filter(|s| is_sent(s, round)) {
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
