//! Received snapshots, reassembled from their parts. Each part decodes alone
//! against the snapshot's baseline, so a snapshot with a lost part still
//! updates the bodies it did carry; it is *complete* once every part arrived,
//! and only a complete snapshot is acknowledged and used as a baseline.
//!
//! A snapshot may carry only some of the world (the server picks what each
//! client needs most, and leaves out what it knows the client holds), so an
//! entity's newest state can be older than the newest snapshot; when its
//! snapshot is dropped from the buffer the state is kept in [`Retired`].
//!
//! A delta names its baseline's tick; a part is refused unless this buffer
//! holds exactly that snapshot, complete (a stale or unknown baseline can
//! never be applied to the wrong state).
//!
//! Each snapshot's entities, and the retired ones, are flat arrays sorted by
//! key ([`Keyed`]).

use std::collections::BTreeMap;
use std::time::Duration;

use quiver_physics::DVec3;
use quiver_protocol::ProtocolError;
use quiver_protocol::datagram::{BodyState, ParticleState, SnapshotBody, SnapshotHeader};
use quiver_protocol::snapshot::{codec, quantize};

use super::keyed::Keyed;

/// How many snapshot ticks are kept (at least the periods of the server's
/// baseline ring: a client is sent one snapshot a period).
const KEEP: usize = 64;

/// One server tick's state as received so far.
#[derive(Clone, Debug, PartialEq)]
pub struct ReceivedSnapshot {
    pub tick: u64,
    pub server_time: f64,
    pub ack_input: u32,
    /// When the first part arrived (local time).
    pub received_at: Duration,
    pub parts_expected: u16,
    pub parts_received: u16,
    pub bodies: Keyed<BodyState>,
    pub particles: Keyed<ParticleState>,
    /// The tick this snapshot's parts are deltas against (0: full).
    pub baseline: u64,
    seen: Vec<bool>,
}

impl ReceivedSnapshot {
    pub fn is_complete(&self) -> bool {
        self.parts_received == self.parts_expected
    }
}

/// Why a snapshot part was not used.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SnapshotRefused {
    #[error("part {part} of {parts} is out of range")]
    BadPart { part: u16, parts: u16 },
    #[error("tick {0} is older than every snapshot kept")]
    TooOld(u64),
    #[error("part disagrees with earlier parts of tick {0}, or repeats one")]
    Inconsistent(u64),
    #[error("baseline tick {0} is not held complete")]
    MissingBaseline(u64),
    #[error(transparent)]
    Malformed(#[from] ProtocolError),
}

#[derive(Clone, Debug, Default)]
pub struct SnapshotBuffer {
    by_tick: BTreeMap<u64, ReceivedSnapshot>,
    retired: Retired,
    refused: u64,
    /// PERF: a part decodes here and is merged out, and the oldest
    /// snapshot's arrays are filled again by the next new one, so that
    /// filing a snapshot allocates nothing once the buffer is full.
    decoded: SnapshotBody,
    spare: Option<ReceivedSnapshot>,
}

/// Each entity's newest state among the snapshots no longer kept, with that
/// snapshot's server time: what the client still knows of a body at rest or
/// far away, which the server sends rarely.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Retired {
    pub bodies: Keyed<(f64, BodyState)>,
    pub particles: Keyed<(f64, ParticleState)>,
}

impl Retired {
    fn absorb(&mut self, snapshot: &ReceivedSnapshot) {
        let time = snapshot.server_time;
        self.bodies
            .merge(snapshot.bodies.values().map(|&b| (time, b)));
        self.particles
            .merge(snapshot.particles.values().map(|&p| (time, p)));
    }
}

impl SnapshotBuffer {
    /// Files a part; returns true when it completed its snapshot, false for a
    /// refused part (counted in [`SnapshotBuffer::refused`]).
    pub fn insert(&mut self, now: Duration, header: SnapshotHeader, payload: &[u8]) -> bool {
        match self.try_insert(now, header, payload) {
            Ok(complete) => complete,
            Err(_) => {
                self.refused += 1;
                false
            }
        }
    }

    /// Files a part, saying why if it is refused.
    pub fn try_insert(
        &mut self,
        now: Duration,
        header: SnapshotHeader,
        payload: &[u8],
    ) -> Result<bool, SnapshotRefused> {
        if header.parts == 0 || header.part >= header.parts {
            return Err(SnapshotRefused::BadPart {
                part: header.part,
                parts: header.parts,
            });
        }
        if let Some((&oldest, _)) = self.by_tick.first_key_value()
            && self.by_tick.len() >= KEEP
            && header.tick < oldest
        {
            return Err(SnapshotRefused::TooOld(header.tick));
        }
        if let Some(entry) = self.by_tick.get(&header.tick)
            && (entry.parts_expected != header.parts
                || entry.baseline != header.baseline
                || entry.seen[usize::from(header.part)])
        {
            return Err(SnapshotRefused::Inconsistent(header.tick));
        }
        let decoded = &mut self.decoded;
        decoded.bodies.clear();
        decoded.particles.clear();
        if header.baseline == 0 {
            codec::decode_part_against(payload, None, decoded)?;
        } else {
            // A complete snapshot's arrays are its whole state in key order.
            let baseline = self
                .by_tick
                .get(&header.baseline)
                .filter(|s| s.is_complete())
                .ok_or(SnapshotRefused::MissingBaseline(header.baseline))?;
            let against = (baseline.bodies.as_slice(), baseline.particles.as_slice());
            codec::decode_part_against(payload, Some(against), decoded)?;
        }
        let spare = &mut self.spare;
        let entry = self.by_tick.entry(header.tick).or_insert_with(|| {
            let (mut bodies, mut particles, mut seen) = match spare.take() {
                Some(old) => (old.bodies, old.particles, old.seen),
                None => Default::default(),
            };
            bodies.clear();
            particles.clear();
            seen.clear();
            seen.resize(usize::from(header.parts), false);
            ReceivedSnapshot {
                tick: header.tick,
                server_time: header.time,
                ack_input: header.ack_input,
                received_at: now,
                parts_expected: header.parts,
                parts_received: 0,
                bodies,
                particles,
                baseline: header.baseline,
                seen,
            }
        });
        entry.seen[usize::from(header.part)] = true;
        entry.parts_received += 1;
        entry.ack_input = entry.ack_input.max(header.ack_input);
        entry.bodies.merge(decoded.bodies.drain(..));
        entry.particles.merge(decoded.particles.drain(..));
        let complete = entry.is_complete();
        while self.by_tick.len() > KEEP {
            if let Some((_, oldest)) = self.by_tick.pop_first() {
                self.retired.absorb(&oldest);
                self.spare = Some(oldest);
            }
        }
        Ok(complete)
    }

    /// What is known of entities whose snapshots are no longer kept.
    pub fn retired(&self) -> &Retired {
        &self.retired
    }

    /// The newest state held of every rigid body, in id order.
    pub fn latest_bodies(&self) -> Vec<BodyState> {
        let mut latest = Keyed::default();
        latest.merge(self.retired.bodies.values().map(|&(_, b)| b));
        for s in self.by_tick.values() {
            latest.merge(s.bodies.values().copied());
        }
        latest.as_slice().to_vec()
    }

    /// Parts refused so far (bad, inconsistent, or without their baseline).
    pub fn refused(&self) -> u64 {
        self.refused
    }

    /// The newest complete snapshot's tick: what the client acknowledges
    /// (0: none), so the server deltas only against a state held whole.
    pub fn ack_tick(&self) -> u64 {
        self.by_tick
            .values()
            .rev()
            .find(|s| s.is_complete())
            .map_or(0, |s| s.tick)
    }

    pub fn newest_tick(&self) -> Option<u64> {
        self.by_tick.last_key_value().map(|(&t, _)| t)
    }

    /// Positions of the avatars in the newest snapshot (particles from
    /// `first_avatar` on) but the one of particle `own`.
    pub fn avatars_except(&self, first_avatar: u32, own: u32) -> Vec<(u32, DVec3)> {
        let Some(newest) = self.newest() else {
            return Vec::new();
        };
        newest
            .particles
            .range(first_avatar..)
            .iter()
            .filter(|p| p.index != own)
            .map(|p| (p.index, quantize::position_from(p.position)))
            .collect()
    }

    pub fn newest(&self) -> Option<&ReceivedSnapshot> {
        self.by_tick.last_key_value().map(|(_, s)| s)
    }

    pub fn get(&self, tick: u64) -> Option<&ReceivedSnapshot> {
        self.by_tick.get(&tick)
    }

    pub fn iter(&self) -> impl DoubleEndedIterator<Item = &ReceivedSnapshot> {
        self.by_tick.values()
    }

    pub fn len(&self) -> usize {
        self.by_tick.len()
    }

    pub fn is_empty(&self) -> bool {
        self.by_tick.is_empty()
    }
}
