//! The jitter buffer: remote state rendered at `server time - delay`, between
//! the two received snapshots around that time that carry the entity
//! (positions linearly, rigid orientations by slerp; a snapshot need not carry
//! every entity, and one whose snapshots were all dropped is known from the
//! buffer's retired states). Past the newest snapshot a body is extrapolated
//! with its velocity for at most [`MAX_EXTRAPOLATION`], then held.
//!
//! The delay adapts: enough snapshot intervals to bridge the longest run of
//! lost snapshots seen recently (at least [`MIN_LOST_IN_A_ROW`]), plus the high
//! quantile of lateness. At 30 snapshots/s and a clean link that is
//! `3 × 33 ms = 100 ms`, Valve's and Fiedler's figure. It moves slowly (the
//! rendered clock runs at most [`MAX_WARP`] faster or slower than real time),
//! so the view never jumps when the delay changes.

use std::collections::VecDeque;
use std::time::Duration;

use quiver_physics::{DQuat, DVec3};
use quiver_protocol::datagram::{BodyState, ParticleState};
use quiver_protocol::snapshot::quantize;

use super::snapshots::{ReceivedSnapshot, Retired, SnapshotBuffer};

/// Longest extrapolation past the newest snapshot (s); then the body is held.
pub const MAX_EXTRAPOLATION: f64 = 0.25;
/// Slower than this (m/s), a body's last state is taken for rest: when
/// snapshots that arrived left it out (the server had nothing newer), it is
/// shown at rest until the last of them and only then moves toward its next
/// state, instead of drifting there over the whole gap.
pub const SETTLED_SPEED: f64 = 0.05;
/// Lost snapshots in a row the delay always bridges.
pub const MIN_LOST_IN_A_ROW: u32 = 2;
/// Most lost snapshots in a row the delay grows to bridge.
pub const MAX_LOST_IN_A_ROW: u32 = 6;
/// How fast the rendered clock may run faster or slower than real time.
pub const MAX_WARP: f64 = 0.1;
/// Lateness quantile added to the delay.
pub const JITTER_QUANTILE: f64 = 0.95;
/// How long a run of losses counts toward the delay.
const LOSS_MEMORY: Duration = Duration::from_secs(5);

/// How a rendered state was obtained.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sampled {
    /// Between two snapshots.
    Interpolated,
    /// Ahead of the newest snapshot by at most [`MAX_EXTRAPOLATION`].
    Extrapolated,
    /// Too far from any snapshot: the last extrapolated (or first known) state.
    Held,
    /// Snapshots arrive but have not carried it for a while: the server had
    /// nothing newer for this client (it was at rest, or is far away and sent
    /// rarely). Its last known state, extrapolated at most
    /// [`MAX_EXTRAPOLATION`].
    Settled,
    /// The client's own prediction.
    Predicted,
}

/// A rigid body as a renderer draws it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderedBody {
    pub id: u32,
    pub position: DVec3,
    pub orientation: DQuat,
    pub velocity: DVec3,
    pub sampled: Sampled,
}

/// A free particle (rope, cloth, avatar, sphere) as a renderer draws it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderedParticle {
    pub index: u32,
    pub position: DVec3,
    pub velocity: DVec3,
    pub sampled: Sampled,
}

/// The adaptive interpolation delay.
#[derive(Clone, Debug)]
pub struct Interpolator {
    interval: f64,
    delay: f64,
    last_adjust: Option<Duration>,
    last_time: Option<f64>,
    losses: VecDeque<(Duration, u32)>,
}

impl Interpolator {
    /// For snapshots every `interval` seconds.
    pub fn new(interval: f64) -> Self {
        let interval = if interval > 0.0 { interval } else { 1.0 / 30.0 };
        Self {
            interval,
            delay: interval * f64::from(1 + MIN_LOST_IN_A_ROW),
            last_adjust: None,
            last_time: None,
            losses: VecDeque::new(),
        }
    }

    /// The current delay behind the fastest arrivals (s).
    pub fn delay(&self) -> f64 {
        self.delay
    }

    /// Notes a snapshot's server time, to count the ones lost between.
    pub fn on_snapshot(&mut self, now: Duration, server_time: f64) {
        if let Some(last) = self.last_time
            && server_time > last
        {
            let missing = ((server_time - last) / self.interval).round() as i64 - 1;
            if missing > 0 {
                self.losses
                    .push_back((now, missing.min(i64::from(u32::MAX)) as u32));
            }
        }
        if self.last_time.is_none_or(|last| server_time > last) {
            self.last_time = Some(server_time);
        }
        while self
            .losses
            .front()
            .is_some_and(|(at, _)| now.saturating_sub(*at) > LOSS_MEMORY)
        {
            self.losses.pop_front();
        }
    }

    /// The delay the link calls for: lost runs to bridge plus lateness.
    pub fn target_delay(&self, jitter: f64) -> f64 {
        let worst_run = self.losses.iter().map(|(_, n)| *n).max().unwrap_or(0);
        let bridge = worst_run.clamp(MIN_LOST_IN_A_ROW, MAX_LOST_IN_A_ROW);
        self.interval * f64::from(1 + bridge) + jitter
    }

    /// Moves the delay toward `target_delay(jitter)` at no more than
    /// [`MAX_WARP`] seconds per second.
    pub fn adapt(&mut self, now: Duration, jitter: f64) {
        let target = self.target_delay(jitter);
        let elapsed = self
            .last_adjust
            .map_or(0.0, |t| now.saturating_sub(t).as_secs_f64());
        let limit = elapsed * MAX_WARP;
        self.delay += (target - self.delay).clamp(-limit, limit);
        self.last_adjust = Some(now);
    }
}

/// The received snapshots in time order, split at `time`: those at or before
/// it, then those after.
struct Timeline<'a> {
    snapshots: Vec<&'a ReceivedSnapshot>,
    /// Snapshots still arrive: `time` is within extrapolation of the newest.
    live: bool,
    retired: &'a Retired,
    time: f64,
    split: usize,
}

impl<'a> Timeline<'a> {
    fn new(buffer: &'a SnapshotBuffer, time: f64) -> Self {
        let snapshots: Vec<&ReceivedSnapshot> = buffer.iter().collect();
        let split = snapshots.partition_point(|s| s.server_time <= time);
        let newest = snapshots.last().map(|s| s.server_time);
        let live = newest.is_some_and(|t| time <= t + MAX_EXTRAPOLATION);
        Self {
            live,
            snapshots,
            retired: buffer.retired(),
            time,
            split,
        }
    }

    /// Every key `keys` lists in any snapshot held or among the retired.
    fn keys<I: Iterator<Item = u32>>(
        &self,
        keys: impl Fn(&'a ReceivedSnapshot) -> I,
        retired: impl Iterator<Item = u32>,
    ) -> Vec<u32> {
        let mut all: Vec<u32> = self.snapshots.iter().flat_map(|s| keys(s)).collect();
        all.extend(retired);
        all.sort_unstable();
        all.dedup();
        all
    }

    /// The newest snapshot time strictly between `t0` and `t1` (`t0` if none
    /// arrived in between).
    fn last_between(&self, t0: f64, t1: f64) -> f64 {
        let end = self.snapshots.partition_point(|s| s.server_time < t1);
        self.snapshots[..end]
            .last()
            .map_or(t0, |s| s.server_time.max(t0))
    }

    /// `before` as the sample to move from toward `after`: a state at rest
    /// that arrived snapshots left out stays put until the last of them.
    fn departure(
        &self,
        before: Option<(f64, Kinematic)>,
        after: Option<f64>,
    ) -> Option<(f64, Kinematic)> {
        match (before, after) {
            (Some((t0, k)), Some(t1)) if k.velocity.length() < SETTLED_SPEED => {
                Some((self.last_between(t0, t1), k))
            }
            (before, _) => before,
        }
    }

    /// A state held past its last snapshot while newer snapshots still
    /// arrive is settled, not stalled.
    fn classify(&self, sampled: Sampled, known_before: bool) -> Sampled {
        if sampled == Sampled::Held && known_before && self.live {
            Sampled::Settled
        } else {
            sampled
        }
    }

    /// Where `find` has an entry, nearest to `time` on each side; an entry
    /// retired from the buffer (older than every snapshot held) stands in
    /// for a missing side.
    fn item<T>(
        &self,
        find: impl Fn(&'a ReceivedSnapshot) -> Option<&'a T>,
        retired: Option<&'a (f64, T)>,
    ) -> (Timed<'a, T>, Timed<'a, T>) {
        let mut before = self.snapshots[..self.split]
            .iter()
            .rev()
            .find_map(|s| find(s).map(|item| (s.server_time, item)));
        let mut after = self.snapshots[self.split..]
            .iter()
            .find_map(|s| find(s).map(|item| (s.server_time, item)));
        if let Some((t, item)) = retired {
            if *t <= self.time {
                before = before.or(Some((*t, item)));
            } else if before.is_none() {
                after = after.or(Some((*t, item)));
            }
        }
        (before, after)
    }
}

/// An item of a snapshot and that snapshot's server time.
type Timed<'a, T> = Option<(f64, &'a T)>;

struct Kinematic {
    position: DVec3,
    orientation: DQuat,
    velocity: DVec3,
}

fn body_kinematic(b: &BodyState) -> Kinematic {
    Kinematic {
        position: quantize::position_from(b.position),
        orientation: quantize::orientation_from(b.orientation),
        velocity: quantize::velocity_from(b.velocity),
    }
}

fn particle_kinematic(p: &ParticleState) -> Kinematic {
    Kinematic {
        position: quantize::position_from(p.position),
        orientation: DQuat::IDENTITY,
        velocity: quantize::velocity_from(p.velocity),
    }
}

/// One item at `time` from its neighbours in time.
fn sample(
    time: f64,
    before: Option<(f64, Kinematic)>,
    after: Option<(f64, Kinematic)>,
) -> Option<(Kinematic, Sampled)> {
    match (before, after) {
        (Some((t0, a)), Some((t1, b))) => {
            let alpha = ((time - t0) / (t1 - t0)).clamp(0.0, 1.0);
            Some((
                Kinematic {
                    position: a.position.lerp(b.position, alpha),
                    orientation: a.orientation.slerp(b.orientation, alpha),
                    velocity: a.velocity.lerp(b.velocity, alpha),
                },
                Sampled::Interpolated,
            ))
        }
        (Some((t0, a)), None) => {
            let ahead = (time - t0).max(0.0);
            let used = ahead.min(MAX_EXTRAPOLATION);
            let how = if ahead <= MAX_EXTRAPOLATION {
                Sampled::Extrapolated
            } else {
                Sampled::Held
            };
            Some((
                Kinematic {
                    position: a.position + a.velocity * used,
                    ..a
                },
                how,
            ))
        }
        (None, Some((_, b))) => Some((b, Sampled::Held)),
        (None, None) => None,
    }
}

/// Every rigid body of the snapshots at server time `time`.
pub fn bodies_at(buffer: &SnapshotBuffer, time: f64) -> Vec<RenderedBody> {
    let timeline = Timeline::new(buffer, time);
    let ids = timeline.keys(|s| s.bodies.keys(), timeline.retired.bodies.keys());
    ids.into_iter()
        .filter_map(|id| body_on(&timeline, time, id))
        .collect()
}

/// Rigid body `id` at server time `time`.
pub fn body_at(buffer: &SnapshotBuffer, time: f64, id: u32) -> Option<RenderedBody> {
    body_on(&Timeline::new(buffer, time), time, id)
}

fn body_on(timeline: &Timeline<'_>, time: f64, id: u32) -> Option<RenderedBody> {
    let (before, after) = timeline.item(|s| s.bodies.get(&id), timeline.retired.bodies.get(&id));
    let departure = timeline.departure(
        before.map(|(t, b)| (t, body_kinematic(b))),
        after.map(|(t, _)| t),
    );
    let (k, sampled) = sample(time, departure, after.map(|(t, b)| (t, body_kinematic(b))))?;
    let sampled = timeline.classify(sampled, before.is_some());
    Some(RenderedBody {
        id,
        position: k.position,
        orientation: k.orientation,
        velocity: k.velocity,
        sampled,
    })
}

/// Every free particle of the snapshots at server time `time`.
pub fn particles_at(buffer: &SnapshotBuffer, time: f64) -> Vec<RenderedParticle> {
    let timeline = Timeline::new(buffer, time);
    let ids = timeline.keys(|s| s.particles.keys(), timeline.retired.particles.keys());
    ids.into_iter()
        .filter_map(|index| particle_on(&timeline, time, index))
        .collect()
}

/// Free particle `index` at server time `time`.
pub fn particle_at(buffer: &SnapshotBuffer, time: f64, index: u32) -> Option<RenderedParticle> {
    particle_on(&Timeline::new(buffer, time), time, index)
}

fn particle_on(timeline: &Timeline<'_>, time: f64, index: u32) -> Option<RenderedParticle> {
    let (before, after) = timeline.item(
        |s| s.particles.get(&index),
        timeline.retired.particles.get(&index),
    );
    let departure = timeline.departure(
        before.map(|(t, p)| (t, particle_kinematic(p))),
        after.map(|(t, _)| t),
    );
    let (k, sampled) = sample(
        time,
        departure,
        after.map(|(t, p)| (t, particle_kinematic(p))),
    )?;
    let sampled = timeline.classify(sampled, before.is_some());
    Some(RenderedParticle {
        index,
        position: k.position,
        velocity: k.velocity,
        sampled,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use quiver_protocol::datagram::{SnapshotBody, SnapshotHeader};
    use quiver_protocol::snapshot::codec;

    fn snapshot(buffer: &mut SnapshotBuffer, tick: u64, time: f64, x: f64, angle: f64) {
        let body = SnapshotBody {
            bodies: vec![BodyState {
                id: 3,
                position: quantize::position(DVec3::new(x, 1.0, 0.0)),
                orientation: quantize::orientation(DQuat::from_rotation_y(angle)),
                velocity: quantize::velocity(DVec3::new(2.0, 0.0, 0.0)),
            }],
            particles: vec![ParticleState::new(
                7,
                DVec3::new(0.0, x, 0.0),
                DVec3::new(0.0, 2.0, 0.0),
            )],
        };
        insert(buffer, tick, time, body);
    }

    #[test]
    fn between_snapshots_positions_lerp_and_orientations_slerp() {
        let mut buffer = SnapshotBuffer::default();
        snapshot(&mut buffer, 2, 0.1, 1.0, 0.0);
        snapshot(&mut buffer, 4, 0.2, 2.0, 1.0);
        let body = body_at(&buffer, 0.175, 3).expect("body");
        assert_eq!(body.sampled, Sampled::Interpolated);
        assert!((body.position.x - 1.75).abs() < 2e-3, "{}", body.position);
        let angle = body.orientation.angle_between(DQuat::IDENTITY);
        assert!((angle - 0.75).abs() < 1e-3, "{angle}");
        let particle = particle_at(&buffer, 0.125, 7).expect("particle");
        assert!((particle.position.y - 1.25).abs() < 2e-3);
    }

    #[test]
    fn a_lost_snapshot_is_bridged_by_its_neighbours() {
        let mut buffer = SnapshotBuffer::default();
        snapshot(&mut buffer, 1, 0.1, 1.0, 0.0);
        // 0.2 and 0.3 lost
        snapshot(&mut buffer, 4, 0.4, 4.0, 0.0);
        let body = body_at(&buffer, 0.25, 3).expect("body");
        assert_eq!(body.sampled, Sampled::Interpolated);
        assert!((body.position.x - 2.5).abs() < 2e-3);
    }

    fn insert(buffer: &mut SnapshotBuffer, tick: u64, time: f64, body: SnapshotBody) {
        let header = SnapshotHeader {
            tick,
            time,
            baseline: 0,
            ack_input: 0,
            part: 0,
            parts: 1,
        };
        let parts = codec::encode(&body, None, 1100).expect("encodes");
        assert_eq!(parts.len(), 1);
        assert!(buffer.insert(Duration::ZERO, header, &parts[0]));
    }

    fn box_at(x: f64, speed: f64) -> SnapshotBody {
        SnapshotBody {
            bodies: vec![BodyState {
                id: 3,
                position: quantize::position(DVec3::new(x, 1.0, 0.0)),
                orientation: quantize::orientation(DQuat::IDENTITY),
                velocity: quantize::velocity(DVec3::new(speed, 0.0, 0.0)),
            }],
            particles: Vec::new(),
        }
    }

    #[test]
    fn a_body_at_rest_left_out_of_snapshots_stays_put_until_it_moves() {
        let mut buffer = SnapshotBuffer::default();
        insert(&mut buffer, 1, 1.0, box_at(0.0, 0.0));
        // The server had nothing newer for it: two snapshots without it.
        insert(&mut buffer, 2, 1.1, SnapshotBody::default());
        insert(&mut buffer, 3, 1.2, SnapshotBody::default());
        insert(&mut buffer, 4, 1.3, box_at(1.0, 10.0));
        let resting = body_at(&buffer, 1.15, 3).expect("body");
        assert_eq!(resting.sampled, Sampled::Interpolated);
        assert!(resting.position.x.abs() < 2e-3, "{}", resting.position);
        let moving = body_at(&buffer, 1.25, 3).expect("body");
        assert!(
            (moving.position.x - 0.5).abs() < 2e-3,
            "{}",
            moving.position
        );
        // A moving body across lost snapshots (none arrived between) is
        // interpolated across the whole gap.
        let mut lossy = SnapshotBuffer::default();
        insert(&mut lossy, 1, 1.0, box_at(0.0, 3.0));
        insert(&mut lossy, 4, 1.3, box_at(0.9, 3.0));
        let bridged = body_at(&lossy, 1.15, 3).expect("body");
        assert!(
            (bridged.position.x - 0.45).abs() < 2e-3,
            "{}",
            bridged.position
        );
    }

    #[test]
    fn extrapolation_stops_after_a_quarter_second() {
        let mut buffer = SnapshotBuffer::default();
        snapshot(&mut buffer, 1, 1.0, 0.0, 0.0);
        let near = body_at(&buffer, 1.1, 3).expect("body");
        assert_eq!(near.sampled, Sampled::Extrapolated);
        assert!((near.position.x - 0.2).abs() < 2e-3);
        let far = body_at(&buffer, 3.0, 3).expect("body");
        assert_eq!(far.sampled, Sampled::Held);
        // Snapshots that go on without the body: it is settled, not stalled.
        insert(&mut buffer, 90, 3.0, SnapshotBody::default());
        let settled = body_at(&buffer, 3.0, 3).expect("body");
        assert_eq!(settled.sampled, Sampled::Settled);
        assert_eq!(settled.position, far.position);
        assert!((far.position.x - 2.0 * MAX_EXTRAPOLATION).abs() < 2e-3);
        assert_eq!(bodies_at(&buffer, 3.0).len(), 1);
    }

    #[test]
    fn the_delay_grows_with_loss_runs_and_moves_slowly() {
        let interval = 1.0 / 30.0;
        let mut interp = Interpolator::new(interval);
        assert!((interp.delay() - 0.1).abs() < 1e-9);
        interp.on_snapshot(Duration::ZERO, 1.0);
        // Four lost in a row.
        interp.on_snapshot(Duration::from_millis(170), 1.0 + 5.0 * interval);
        assert!((interp.target_delay(0.0) - 5.0 * interval).abs() < 1e-9);
        interp.adapt(Duration::from_millis(170), 0.0);
        interp.adapt(Duration::from_millis(270), 0.0);
        assert!(
            (interp.delay() - (0.1 + 0.01)).abs() < 1e-9,
            "{}",
            interp.delay()
        );
    }
}
