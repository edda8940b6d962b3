//! What a snapshot holds, and the snapshots kept: every rigid body as a
//! quantised pose (not its particles) and every other movable particle as a
//! quantised position, both with velocities. Immovable particles are in the
//! `Welcome` instead.
//!
//! The world's bodies and free particles are numbered once, as *entities*
//! (bodies by id, then particles by index: the codec's order), so that
//! everything the snapshot path keeps per entity, per snapshot or per client,
//! is a flat array indexed by entity. A captured [`Frame`] also records, per
//! entity, the snapshot its current state first appeared in: whether a client
//! holds an entity's current state is then two integer comparisons, with no
//! copy of what it was sent.

use std::collections::VecDeque;
use std::sync::Arc;

use quiver_physics::bodies::BodyId;
use quiver_physics::{DVec3, World};
use quiver_protocol::datagram::{BodyState, ParticleState, SnapshotBody};
use quiver_protocol::snapshot::quantize;

/// An entity: a rigid body or a free particle, numbered by [`SnapshotLayout`].
pub type EntityId = u32;

/// No entry (an entity not in a snapshot).
pub const ABSENT: u32 = u32::MAX;

/// The world's entities: the rigid bodies (by id), then the particles that
/// travel on their own (by index), with each one's wire key.
#[derive(Debug, Default)]
pub struct SnapshotLayout {
    particle_count: usize,
    /// Rigid body ids, increasing: entities `0..bodies.len()`.
    bodies: Vec<u32>,
    /// Particle indices not in a rigid body, increasing: the entities after the bodies.
    particles: Vec<u32>,
}

impl SnapshotLayout {
    pub fn of(world: &World) -> Self {
        let mut in_rigid_body = vec![false; world.particle_count()];
        let mut bodies = Vec::new();
        for id in world.bodies().rigid_ids() {
            if let Some(body) = world.bodies().get(id) {
                bodies.push(id.0);
                for &p in &body.particles {
                    in_rigid_body[p as usize] = true;
                }
            }
        }
        bodies.sort_unstable();
        let particles = (0..world.particle_count() as u32)
            .filter(|&i| !in_rigid_body[i as usize])
            .collect();
        Self {
            particle_count: world.particle_count(),
            bodies,
            particles,
        }
    }

    /// How many entities there are.
    pub fn entities(&self) -> usize {
        self.bodies.len() + self.particles.len()
    }

    /// The entity of free particle `index` (`None` for a particle of a rigid body).
    pub fn entity_of_particle(&self, index: u32) -> Option<EntityId> {
        self.particles
            .binary_search(&index)
            .ok()
            .map(|k| (self.bodies.len() + k) as EntityId)
    }

    /// Captures `world` at `tick` as snapshot number `seq`; `previous` (the
    /// snapshot before, if kept) tells which entities changed.
    pub fn capture(
        &mut self,
        world: &World,
        seq: u32,
        tick: u64,
        previous: Option<&Frame>,
    ) -> Frame {
        if self.particle_count != world.particle_count() {
            *self = Self::of(world);
        }
        let particles = world.particles();
        let h = world.substep_dt();
        let velocity =
            |i: usize| (particles.positions()[i] - particles.previous_positions()[i]) / h;
        let mut state = SnapshotBody::default();
        for &id in &self.bodies {
            let body_id = BodyId(id);
            let (Some(pose), Some(b)) = (world.body_pose(body_id), world.bodies().get(body_id))
            else {
                continue;
            };
            let mean_velocity = b
                .particles
                .iter()
                .fold(DVec3::ZERO, |acc, &p| acc + velocity(p as usize))
                / b.particles.len().max(1) as f64;
            state.bodies.push(BodyState {
                id,
                position: quantize::position(pose.position),
                orientation: quantize::orientation(pose.orientation),
                velocity: quantize::velocity(mean_velocity),
            });
        }
        let inverse_masses = particles.inverse_masses();
        for &i in &self.particles {
            let i = i as usize;
            if inverse_masses[i] > 0.0 {
                state.particles.push(ParticleState::new(
                    i as u32,
                    particles.positions()[i],
                    velocity(i),
                ));
            }
        }
        self.frame(seq, tick, world.time(), state, previous)
    }

    /// The frame of `state` (keys increasing, each one of this layout's) as
    /// snapshot `seq` at `tick` and `time`; `previous` (the snapshot before,
    /// if kept) tells which entities changed.
    pub fn frame(
        &self,
        seq: u32,
        tick: u64,
        time: f64,
        state: SnapshotBody,
        previous: Option<&Frame>,
    ) -> Frame {
        let n = self.entities();
        let mut at = vec![ABSENT; n];
        let mut place = |keys: &[u32], present: &mut dyn Iterator<Item = u32>, offset: usize| {
            let mut e = 0;
            for (i, key) in present.enumerate() {
                while e < keys.len() && keys[e] < key {
                    e += 1;
                }
                if e < keys.len() && keys[e] == key {
                    at[offset + e] = i as u32;
                }
            }
        };
        place(&self.bodies, &mut state.bodies.iter().map(|b| b.id), 0);
        place(
            &self.particles,
            &mut state.particles.iter().map(|p| p.index),
            self.bodies.len(),
        );
        let mut frame = Frame {
            seq,
            round: seq,
            tick,
            time,
            bodies: self.bodies.len(),
            at,
            changed: vec![seq; n],
            state,
        };
        if let Some(previous) = previous.filter(|p| p.at.len() == n) {
            for e in 0..n {
                if frame.same_as(previous, e as EntityId) {
                    frame.changed[e] = previous.changed[e];
                }
            }
        }
        frame
    }

    /// A layout of the given body ids and free-particle indices (each
    /// increasing): frames made by hand, for tests.
    #[cfg(test)]
    pub fn from_keys(bodies: Vec<u32>, particles: Vec<u32>) -> Self {
        Self {
            particle_count: 0,
            bodies,
            particles,
        }
    }
}

/// One captured snapshot: the state of every entity in it, and per entity
/// where it is in that state and since which snapshot it has been so.
#[derive(Debug)]
pub struct Frame {
    /// Its number: snapshots captured before it.
    pub seq: u32,
    /// The snapshot period it was captured in ([`super::stagger::Turn::round`]):
    /// a client is sent one capture per period, so its choices advance by
    /// this, not by `seq` (which counts every tick's capture).
    pub round: u32,
    pub tick: u64,
    /// The world's time at that tick.
    pub time: f64,
    /// Entities `0..bodies` are bodies.
    bodies: usize,
    /// Per entity: its index in `state.bodies` or `state.particles`, or [`ABSENT`].
    at: Vec<u32>,
    /// Per entity: the first snapshot its current state (or absence) was in.
    changed: Vec<u32>,
    /// Every entity present, in the codec's order.
    pub state: SnapshotBody,
}

/// One entity's state in a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EntityState<'a> {
    Body(&'a BodyState),
    Particle(&'a ParticleState),
}

impl Frame {
    pub fn entities(&self) -> usize {
        self.at.len()
    }

    /// Whether `e` is a body (else a free particle).
    pub fn is_body(&self, e: EntityId) -> bool {
        (e as usize) < self.bodies
    }

    /// The snapshot `e`'s current state first appeared in.
    pub fn changed(&self, e: EntityId) -> u32 {
        self.changed[e as usize]
    }

    /// `e`'s state, if it is in this snapshot.
    pub fn get(&self, e: EntityId) -> Option<EntityState<'_>> {
        let i = self.at[e as usize];
        if i == ABSENT {
            None
        } else if self.is_body(e) {
            Some(EntityState::Body(&self.state.bodies[i as usize]))
        } else {
            Some(EntityState::Particle(&self.state.particles[i as usize]))
        }
    }

    fn same_as(&self, other: &Frame, e: EntityId) -> bool {
        self.get(e) == other.get(e)
    }

    /// Appends the state of each of `entities` (increasing, all present) to `out`.
    pub fn gather(&self, entities: &[EntityId], out: &mut SnapshotBody) {
        for &e in entities {
            match self.get(e) {
                Some(EntityState::Body(b)) => out.bodies.push(*b),
                Some(EntityState::Particle(p)) => out.particles.push(*p),
                None => {}
            }
        }
    }

    /// `e`'s quantised position, if present.
    pub fn position(&self, e: EntityId) -> Option<[i32; 3]> {
        self.get(e).map(|s| match s {
            EntityState::Body(b) => b.position,
            EntityState::Particle(p) => p.position,
        })
    }

    /// Whether `e` is present and moving.
    pub fn is_moving(&self, e: EntityId) -> bool {
        self.get(e).is_some_and(|s| match s {
            EntityState::Body(b) => b.velocity != [0; 3],
            EntityState::Particle(p) => p.velocity != [0; 3],
        })
    }
}

/// Snapshot periods kept as baselines: a client's ack older than this many
/// periods gets a full snapshot. The client keeps at least as many of its
/// snapshots (`SnapshotBuffer` keeps 64, one per period), so a delta's
/// baseline is still there.
pub const BASELINE_PERIODS: u32 = 32;

/// The most captures kept, whatever the periods: with a capture on every
/// tick, a tick rate far above the snapshot rate (over 16 ticks a period)
/// keeps fewer periods rather than unbounded memory.
pub const MAX_CAPTURES: usize = 512;

/// The recent captures, newest last, each shared by every client's
/// encoding that uses it as a baseline. A capture is made on every tick
/// that serves someone, so the ring is held over a span of world time
/// (the same [`BASELINE_PERIODS`] periods whatever the ticks per period),
/// not a count.
#[derive(Debug, Default)]
pub struct SnapshotRing {
    frames: VecDeque<Arc<Frame>>,
    pushed: u32,
}

impl SnapshotRing {
    /// How many snapshots were ever pushed: the next one's number.
    pub fn sequence(&self) -> u32 {
        self.pushed
    }

    pub fn newest(&self) -> Option<&Arc<Frame>> {
        self.frames.back()
    }

    /// Adds `frame` (the newest) and lets go of those `span` seconds of
    /// world time or more older than it (and beyond [`MAX_CAPTURES`]).
    pub fn push(&mut self, frame: Arc<Frame>, span: f64) {
        // Captures are whole ticks apart: a margin far below a tick keeps
        // a capture exactly `span` old from staying by rounding.
        let oldest = frame.time - span + 1e-6;
        self.pushed = self.pushed.wrapping_add(1);
        self.frames.push_back(frame);
        while self.frames.len() > MAX_CAPTURES
            || self.frames.len() > 1 && self.frames.front().is_some_and(|f| f.time < oldest)
        {
            self.frames.pop_front();
        }
    }

    /// The snapshot of `tick`, if it is still kept (0 is never a snapshot).
    pub fn get(&self, tick: u64) -> Option<&Arc<Frame>> {
        if tick == 0 {
            return None;
        }
        self.frames
            .binary_search_by_key(&tick, |f| f.tick)
            .ok()
            .map(|i| &self.frames[i])
    }

    /// The snapshot numbered `seq`, if it is still kept.
    pub fn by_seq(&self, seq: u32) -> Option<&Arc<Frame>> {
        let oldest = self.frames.front()?.seq;
        let i = seq.wrapping_sub(oldest) as usize;
        self.frames.get(i).filter(|f| f.seq == seq)
    }
}

/// The snapshot state of `world` (computes the layout on the spot; the server
/// keeps its layout between ticks instead).
pub fn capture(world: &World) -> SnapshotBody {
    SnapshotLayout::of(world).capture(world, 0, 0, None).state
}

/// What one tick's snapshots did, for the counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Sent {
    pub datagrams: u64,
    /// Encodings the codec refused: those clients got nothing this time.
    pub unencodable: u64,
    /// What the choices of the clients served went through (none when every
    /// client gets the whole world).
    pub tally: Tally,
}

impl std::ops::AddAssign for Sent {
    fn add_assign(&mut self, other: Self) {
        self.datagrams += other.datagrams;
        self.unencodable += other.unencodable;
        self.tally += other.tally;
    }
}

/// How many entities one or more clients' choices went through: those
/// within the interest radius, those looked at (the near ones of this
/// snapshot's rings and the far slice), those due and those chosen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Tally {
    pub clients: u64,
    pub near: u64,
    pub looked: u64,
    pub due: u64,
    pub chosen: u64,
    /// The chosen entities' estimated bits.
    pub bits: u64,
}

impl std::ops::AddAssign for Tally {
    fn add_assign(&mut self, other: Self) {
        self.clients += other.clients;
        self.near += other.near;
        self.looked += other.looked;
        self.due += other.due;
        self.chosen += other.chosen;
        self.bits += other.bits;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A capture of nothing at `tick`, `1 / tick_hz` apart.
    fn frame(seq: u32, tick: u64, tick_hz: f64) -> Arc<Frame> {
        let layout = SnapshotLayout::from_keys(Vec::new(), Vec::new());
        let time = tick as f64 / tick_hz;
        Arc::new(layout.frame(seq, tick, time, SnapshotBody::default(), None))
    }

    #[test]
    fn the_ring_holds_the_same_periods_whatever_the_ticks_per_period() {
        let span = f64::from(BASELINE_PERIODS) / 30.0;
        for (tick_hz, every) in [(30.0, 1), (60.0, 1), (60.0, 2), (120.0, 1)] {
            let mut ring = SnapshotRing::default();
            let mut seq = 0;
            for tick in (1..=400u64).filter(|t| t % every == 0) {
                seq += 1;
                ring.push(frame(seq, tick, tick_hz), span);
            }
            let (oldest, newest) = (ring.frames[0].time, ring.newest().map_or(0.0, |f| f.time));
            let periods = (newest - oldest) * 30.0;
            // The newest and the 31 periods before it, not the 32nd.
            assert!(
                (periods - 31.0).abs() < 1.0 + 1e-9 && periods < 32.0 - 1e-9,
                "{tick_hz} Hz every {every}: {periods} periods held"
            );
            assert!(ring.by_seq(seq).is_some() && ring.get(400).is_some());
        }
    }
}
