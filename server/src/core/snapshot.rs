//! What a snapshot holds: every rigid body as a quantised pose (not its
//! particles) and every other movable particle as a quantised position, both
//! with velocities. Immovable particles are in the `Welcome` instead.

use std::collections::VecDeque;
use std::sync::Arc;

use quiver_physics::{DVec3, World};
use quiver_protocol::datagram::{BodyState, ParticleState, SnapshotBody};
use quiver_protocol::snapshot::quantize;

/// Which particles travel on their own (not as part of a rigid body's pose).
#[derive(Debug, Default)]
pub struct SnapshotLayout {
    in_rigid_body: Vec<bool>,
}

impl SnapshotLayout {
    pub fn of(world: &World) -> Self {
        let mut in_rigid_body = vec![false; world.particle_count()];
        for id in world.bodies().rigid_ids() {
            if let Some(body) = world.bodies().get(id) {
                for &p in &body.particles {
                    in_rigid_body[p as usize] = true;
                }
            }
        }
        Self { in_rigid_body }
    }

    /// The world's movable state now.
    pub fn capture(&mut self, world: &World) -> SnapshotBody {
        if self.in_rigid_body.len() != world.particle_count() {
            *self = Self::of(world);
        }
        let particles = world.particles();
        let h = world.substep_dt();
        let velocity =
            |i: usize| (particles.positions()[i] - particles.previous_positions()[i]) / h;
        let mut body = SnapshotBody::default();
        for id in world.bodies().rigid_ids() {
            let (Some(pose), Some(b)) = (world.body_pose(id), world.bodies().get(id)) else {
                continue;
            };
            let mean_velocity = b
                .particles
                .iter()
                .fold(DVec3::ZERO, |acc, &p| acc + velocity(p as usize))
                / b.particles.len().max(1) as f64;
            body.bodies.push(BodyState {
                id: id.0,
                position: quantize::position(pose.position),
                orientation: quantize::orientation(pose.orientation),
                velocity: quantize::velocity(mean_velocity),
            });
        }
        for (i, &w) in particles.inverse_masses().iter().enumerate() {
            if w > 0.0 && !self.in_rigid_body[i] {
                body.particles.push(ParticleState::new(
                    i as u32,
                    particles.positions()[i],
                    velocity(i),
                ));
            }
        }
        // The codec wants keys in increasing order; rigid ids come that way.
        body.bodies.sort_unstable_by_key(|b| b.id);
        body
    }
}

/// Snapshots kept as baselines: a client's ack older than this many
/// snapshots gets a full snapshot. The client keeps at least as many
/// (`SnapshotBuffer` keeps 64), so a delta's baseline is still there.
pub const BASELINE_RING: usize = 32;

/// The recent snapshots sent, newest last, each shared by every encoding
/// that uses it as a baseline.
#[derive(Debug, Default)]
pub struct SnapshotRing {
    snapshots: VecDeque<(u64, Arc<SnapshotBody>)>,
    pushed: u64,
}

impl SnapshotRing {
    /// How many snapshots were ever pushed: the next one's sequence number.
    pub fn sequence(&self) -> u64 {
        self.pushed
    }

    pub fn push(&mut self, tick: u64, state: Arc<SnapshotBody>) {
        self.pushed += 1;
        self.snapshots.push_back((tick, state));
        while self.snapshots.len() > BASELINE_RING {
            self.snapshots.pop_front();
        }
    }

    /// The newest snapshot and its tick.
    pub fn newest(&self) -> Option<(u64, &Arc<SnapshotBody>)> {
        self.snapshots.back().map(|(tick, state)| (*tick, state))
    }

    /// The snapshot of `tick`, if it is still kept (0 is never a snapshot).
    pub fn get(&self, tick: u64) -> Option<&Arc<SnapshotBody>> {
        if tick == 0 {
            return None;
        }
        self.snapshots
            .binary_search_by_key(&tick, |(t, _)| *t)
            .ok()
            .map(|i| &self.snapshots[i].1)
    }
}

/// The snapshot state of `world` (computes the layout on the spot; the server
/// keeps its layout between ticks instead).
pub fn capture(world: &World) -> SnapshotBody {
    SnapshotLayout::of(world).capture(world)
}

/// One captured snapshot as it is sent.
#[derive(Clone, Copy, Debug)]
pub struct Capture<'a> {
    pub tick: u64,
    /// The world's time at that tick.
    pub time: f64,
    pub state: &'a SnapshotBody,
}

/// What sending one snapshot did, for the counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Sent {
    pub datagrams: u64,
    /// Encodings the codec refused: those clients got nothing this time.
    pub unencodable: u64,
}
