//! Received snapshots, reassembled from their parts. Each part decodes alone,
//! so a snapshot with a lost part still updates the bodies it did carry; it is
//! *complete* once every part arrived.

use std::collections::BTreeMap;
use std::time::Duration;

use quiver_shared::protocol::datagram::{BodyState, ParticleState, SnapshotBody, SnapshotHeader};

/// How many snapshot ticks are kept.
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
    pub bodies: BTreeMap<u32, BodyState>,
    pub particles: BTreeMap<u32, ParticleState>,
    seen: Vec<bool>,
}

impl ReceivedSnapshot {
    pub fn is_complete(&self) -> bool {
        self.parts_received == self.parts_expected
    }
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct SnapshotBuffer {
    by_tick: BTreeMap<u64, ReceivedSnapshot>,
}

impl SnapshotBuffer {
    /// Files a part; returns true when it completed its snapshot.
    pub fn insert(&mut self, now: Duration, header: SnapshotHeader, body: SnapshotBody) -> bool {
        if header.parts == 0 || header.part >= header.parts {
            return false;
        }
        if let Some((&oldest, _)) = self.by_tick.first_key_value()
            && self.by_tick.len() >= KEEP
            && header.tick < oldest
        {
            return false; // older than anything kept
        }
        let entry = self
            .by_tick
            .entry(header.tick)
            .or_insert_with(|| ReceivedSnapshot {
                tick: header.tick,
                server_time: header.time,
                ack_input: header.ack_input,
                received_at: now,
                parts_expected: header.parts,
                parts_received: 0,
                bodies: BTreeMap::new(),
                particles: BTreeMap::new(),
                seen: vec![false; usize::from(header.parts)],
            });
        if header.parts != entry.parts_expected || entry.seen[usize::from(header.part)] {
            return false; // inconsistent or a duplicate
        }
        entry.seen[usize::from(header.part)] = true;
        entry.parts_received += 1;
        entry.ack_input = entry.ack_input.max(header.ack_input);
        for b in body.bodies {
            entry.bodies.insert(b.id, b);
        }
        for p in body.particles {
            entry.particles.insert(p.index, p);
        }
        let complete = entry.is_complete();
        while self.by_tick.len() > KEEP {
            self.by_tick.pop_first();
        }
        complete
    }

    pub fn newest_tick(&self) -> Option<u64> {
        self.by_tick.last_key_value().map(|(&t, _)| t)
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
