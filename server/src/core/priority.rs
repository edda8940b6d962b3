//! What each client is sent, most urgent first: a priority accumulator per
//! body and particle per client (Glenn Fiedler, "State Synchronization").
//!
//! Every snapshot, each entity the client does not already hold adds a weight
//! to its accumulator: a lot for the client's own avatar (always sent), more
//! for what moves than for what has stopped, more the nearer it is to the
//! client's avatar, and very little beyond the interest radius. An entity is
//! due once its accumulator reaches 1; the due ones go in priority order while
//! they fit the snapshot's bit budget, and a sent entity's accumulator starts
//! again from zero. So with room to spare every moving entity goes in every
//! snapshot; under a tight budget the urgent ones go now and the rest catch
//! up; and far ones are refreshed about every `1 / FAR_WEIGHT` snapshots.
//!
//! An entity the client is known to hold (the state it acknowledged, with
//! nothing newer sent since) is not sent at all: a world at rest costs a
//! client only its own avatar. Each snapshot is a delta against the exact
//! subset the client acknowledged, so both sides decode against the same
//! states.

use std::collections::VecDeque;

use quiver_physics::DVec3;
use quiver_protocol::datagram::{BodyState, ParticleState, SnapshotBody};
use quiver_protocol::snapshot::codec;
use quiver_protocol::snapshot::fields::{Bounds, Entity};
use quiver_protocol::snapshot::quantize;

/// Accumulator gain beyond the interest radius: refreshed every 50 snapshots.
pub const FAR_WEIGHT: f32 = 0.02;
/// Gain of a moving entity far away (inside the radius); nearer is more.
const MOVING_WEIGHT: f32 = 1.0;
/// Gain of an entity that changed but has stopped (its final state is due).
const STOPPED_WEIGHT: f32 = 0.5;
/// The distance over which nearness matters most (m): an entity at the
/// avatar gains 5 times a far one's weight, at this distance 3 times, at
/// five times this distance 1.15 times.
const NEAR_SCALE: f64 = 2.0;
/// An entity is due when its accumulator reaches this.
const DUE: f32 = 1.0;
/// Bits a chosen entity costs beyond its state (key gap, changed bit): an
/// estimate, so the budget is filled to within a few entities.
const KEY_BITS: usize = 8;
/// The fewest bits an entity can take (a delta of a few changed fields, with
/// its key): bounds how many candidates a budget can hold.
const MIN_ENTITY_BITS: f64 = 16.0;
/// Candidates that did not fit, after which the budget counts as full.
const MAX_MISSES: usize = 8;
/// Snapshots sent and not yet acknowledged that are remembered: a newer ack
/// than the oldest of them finds what it acknowledges. (The client keeps 64.)
const IN_FLIGHT: usize = 32;

/// What a client holds of one entity, and how urgently it needs it.
#[derive(Clone, Copy, Debug)]
struct Slot<E> {
    priority: f32,
    /// The newest state the client acknowledged and its snapshot tick.
    acked: Option<E>,
    acked_tick: u64,
    /// The state the newest snapshot that carried it had, and its tick.
    sent: Option<E>,
    sent_tick: u64,
}

impl<E> Default for Slot<E> {
    fn default() -> Self {
        Self {
            priority: 0.0,
            acked: None,
            acked_tick: 0,
            sent: None,
            sent_tick: 0,
        }
    }
}

/// What a client has of an entity's current state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Holding {
    /// It acknowledged exactly this state.
    Holds,
    /// This state is on its way (sent after the newest acknowledged snapshot).
    InFlight,
    /// It needs it: changed since, or sent in a snapshot it did not acknowledge.
    Needs,
}

impl<E: Copy + PartialEq> Slot<E> {
    fn holding(&self, current: &E, newest_ack: u64) -> Holding {
        if self.sent.as_ref() != Some(current) {
            return Holding::Needs;
        }
        if self.acked.as_ref() == Some(current) {
            Holding::Holds
        } else if self.sent_tick > newest_ack {
            Holding::InFlight
        } else {
            Holding::Needs
        }
    }

    /// Adds `weight` unless the client has or is getting `current`; whether
    /// it is now due.
    fn accumulate(&mut self, current: &E, newest_ack: u64, weight: impl FnOnce() -> f32) -> bool {
        match self.holding(current, newest_ack) {
            Holding::Holds | Holding::InFlight => {
                self.priority = 0.0;
                false
            }
            Holding::Needs => {
                self.priority += weight();
                self.priority >= DUE
            }
        }
    }

    fn acknowledge(&mut self, tick: u64, state: E) {
        if tick > self.acked_tick {
            self.acked = Some(state);
            self.acked_tick = tick;
        }
    }
}

fn slot<E: Default + Clone>(slots: &mut Vec<E>, key: u32) -> &mut E {
    let i = key as usize;
    if i >= slots.len() {
        slots.resize(i + 1, E::default());
    }
    &mut slots[i]
}

/// What the accumulator reads of an entity besides its key and position.
trait Moving: Entity {
    fn is_moving(&self) -> bool;
}

impl Moving for BodyState {
    fn is_moving(&self) -> bool {
        self.velocity != [0; 3]
    }
}

impl Moving for ParticleState {
    fn is_moving(&self) -> bool {
        self.velocity != [0; 3]
    }
}

/// One entity's accumulator (see [`ClientView::look`]): its priority when due.
fn look_at<E: Moving>(
    slots: &mut Vec<Slot<E>>,
    e: &E,
    newest_ack: u64,
    focus: &Focus,
    far: bool,
) -> Option<f32> {
    if far && focus.is_near(e.position()) {
        return None;
    }
    let s = slot(slots, e.key());
    let due = s.accumulate(e, newest_ack, || {
        if far {
            DUE
        } else {
            focus.weight(e.is_moving(), e.position())
        }
    });
    due.then_some(s.priority)
}

/// Where a client's interest lies.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Focus {
    /// The client's avatar particle (always sent) and its position.
    pub avatar: Option<(u32, DVec3)>,
    /// Entities farther than this from the avatar are sent rarely (0: none).
    pub interest_radius: f64,
}

impl Focus {
    /// Squared distance from the avatar (`None` without one).
    fn distance_squared(&self, position: [i32; 3]) -> Option<f64> {
        let (_, centre) = self.avatar?;
        Some(quantize::position_from(position).distance_squared(centre))
    }

    fn beyond_radius(&self, squared: f64) -> bool {
        self.interest_radius > 0.0 && squared > self.interest_radius * self.interest_radius
    }

    /// Within the interest radius of the avatar (everything, without one).
    fn is_near(&self, position: [i32; 3]) -> bool {
        self.distance_squared(position)
            .is_none_or(|squared| !self.beyond_radius(squared))
    }

    fn weight(&self, moving: bool, position: [i32; 3]) -> f32 {
        let base = if moving {
            MOVING_WEIGHT
        } else {
            STOPPED_WEIGHT
        };
        match self.distance_squared(position) {
            None => base,
            Some(squared) if self.beyond_radius(squared) => FAR_WEIGHT,
            Some(squared) => {
                base * (1.0 + 4.0 / (1.0 + squared / (NEAR_SCALE * NEAR_SCALE))) as f32
            }
        }
    }
}

/// One entity of a snapshot: its index among the bodies or the particles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pick {
    Body(usize),
    Particle(usize),
}

impl Pick {
    /// Its place counting the bodies first, then the particles.
    pub fn order(self, bodies: usize) -> usize {
        match self {
            Pick::Body(i) => i,
            Pick::Particle(i) => bodies + i,
        }
    }
}

/// Which entities a client's accumulators look at this snapshot.
#[derive(Clone, Copy, Debug)]
pub enum Visit<'a> {
    /// All of them (no interest radius).
    All,
    /// Those near the avatar, and a slice of the rest: one of the slice that
    /// the client needs is due now (see [`super::interest`]).
    Near { near: &'a [Pick], slice: &'a [Pick] },
}

/// The per-client state of the priority accumulator and of what the client
/// holds.
#[derive(Debug, Default)]
pub struct ClientView {
    bodies: Vec<Slot<BodyState>>,
    particles: Vec<Slot<ParticleState>>,
    /// Snapshots sent, oldest first, each exactly as sent; the first is the
    /// acknowledged one once an ack arrived (the next delta's baseline).
    in_flight: VecDeque<(u64, SnapshotBody)>,
    acked: u64,
}

impl ClientView {
    /// Files the client's newest acknowledged snapshot tick.
    pub fn acknowledge(&mut self, ack: u64) {
        if ack <= self.acked {
            return;
        }
        self.acked = ack;
        while self.in_flight.front().is_some_and(|(t, _)| *t < ack) {
            self.in_flight.pop_front();
        }
        let Some((tick, sent)) = self.in_flight.front() else {
            return;
        };
        if *tick != ack {
            return;
        }
        for b in &sent.bodies {
            slot(&mut self.bodies, b.id).acknowledge(ack, *b);
        }
        for p in &sent.particles {
            slot(&mut self.particles, p.index).acknowledge(ack, *p);
        }
    }

    /// The acknowledged snapshot as sent, the baseline of the next delta.
    pub fn baseline(&self) -> Option<(u64, &SnapshotBody)> {
        self.in_flight
            .front()
            .filter(|(t, _)| *t == self.acked && self.acked != 0)
            .map(|(t, b)| (*t, b))
    }

    /// The entities of `current` this client gets now: every due one in
    /// priority order while their estimated bits fit `budget_bits` (all of
    /// them without a budget); the own avatar always. Accumulators of the
    /// ones left out keep growing.
    /// `bounds` are those of all of `current` (what the estimate of a full
    /// entity's bits uses; the chosen ones fit within them).
    pub fn select(
        &mut self,
        current: &SnapshotBody,
        bounds: &Bounds,
        focus: &Focus,
        visit: Visit<'_>,
        budget_bits: Option<f64>,
    ) -> SnapshotBody {
        let mut due: Vec<(f32, Pick)> = Vec::new();
        match visit {
            Visit::All => {
                for i in 0..current.bodies.len() {
                    self.look(current, focus, Pick::Body(i), false, &mut due);
                }
                for i in 0..current.particles.len() {
                    self.look(current, focus, Pick::Particle(i), false, &mut due);
                }
            }
            Visit::Near { near, slice } => {
                for &pick in near {
                    self.look(current, focus, pick, false, &mut due);
                }
                for &pick in slice {
                    self.look(current, focus, pick, true, &mut due);
                }
            }
        }
        // The own avatar (which `look` passes over) goes every time.
        if let Some((own, _)) = focus.avatar
            && let Ok(i) = current.particles.binary_search_by_key(&own, |p| p.index)
        {
            due.push((f32::INFINITY, Pick::Particle(i)));
        }
        let mut chosen = SnapshotBody::default();
        match budget_bits {
            None => {
                for (_, pick) in due {
                    push(&mut chosen, current, pick);
                }
            }
            Some(budget) => {
                // Only the most urgent can fit: order those, not all.
                let most = (budget / MIN_ENTITY_BITS) as usize + 1;
                if due.len() > most {
                    due.select_nth_unstable_by(most, |a, b| b.0.total_cmp(&a.0));
                    due.truncate(most);
                }
                due.sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
                let baseline = self.baseline().map(|(_, b)| b);
                let mut used = 0usize;
                let mut misses = 0;
                for (priority, pick) in due {
                    let bits = KEY_BITS + pick_bits(current, baseline, pick, bounds);
                    if priority.is_finite() && (used + bits) as f64 > budget {
                        // Smaller ones may still fit; stop looking soon.
                        misses += 1;
                        if misses > MAX_MISSES {
                            break;
                        }
                        continue;
                    }
                    used += bits;
                    push(&mut chosen, current, pick);
                }
            }
        }
        // The codec wants keys in increasing order.
        chosen.bodies.sort_unstable_by_key(|b| b.id);
        chosen.particles.sort_unstable_by_key(|p| p.index);
        chosen
    }

    /// One entity's accumulator this snapshot; a due one joins `due`. A
    /// `far` look (the rotating slice) makes what the client needs due at
    /// once, and skips what is inside the radius (looked at as near).
    fn look(
        &mut self,
        current: &SnapshotBody,
        focus: &Focus,
        pick: Pick,
        far: bool,
        due: &mut Vec<(f32, Pick)>,
    ) {
        let newest_ack = self.acked;
        let own = focus.avatar.map(|(index, _)| index);
        let looked = match pick {
            Pick::Body(i) => look_at(&mut self.bodies, &current.bodies[i], newest_ack, focus, far),
            Pick::Particle(i) if Some(current.particles[i].index) == own => {
                // Added once, after every look.
                None
            }
            Pick::Particle(i) => look_at(
                &mut self.particles,
                &current.particles[i],
                newest_ack,
                focus,
                far,
            ),
        };
        if let Some(priority) = looked {
            due.push((priority, pick));
        }
    }

    /// The newest snapshot sent to the client and its tick.
    pub fn last_sent(&self) -> Option<(u64, &SnapshotBody)> {
        self.in_flight.back().map(|(tick, sent)| (*tick, sent))
    }

    /// Notes that `sent` went to the client as snapshot `tick`.
    pub fn record_sent(&mut self, tick: u64, sent: SnapshotBody) {
        for b in &sent.bodies {
            let s = slot(&mut self.bodies, b.id);
            s.priority = 0.0;
            s.sent = Some(*b);
            s.sent_tick = tick;
        }
        for p in &sent.particles {
            let s = slot(&mut self.particles, p.index);
            s.priority = 0.0;
            s.sent = Some(*p);
            s.sent_tick = tick;
        }
        self.in_flight.push_back((tick, sent));
        while self.in_flight.len() > IN_FLIGHT {
            self.in_flight.pop_front();
        }
    }
}

fn push(chosen: &mut SnapshotBody, current: &SnapshotBody, pick: Pick) {
    match pick {
        Pick::Body(i) => chosen.bodies.push(current.bodies[i]),
        Pick::Particle(i) => chosen.particles.push(current.particles[i]),
    }
}

fn pick_bits(
    current: &SnapshotBody,
    baseline: Option<&SnapshotBody>,
    pick: Pick,
    bounds: &Bounds,
) -> usize {
    fn find<E: Entity>(entities: &[E], key: u32) -> Option<&E> {
        entities
            .binary_search_by_key(&key, Entity::key)
            .ok()
            .map(|i| &entities[i])
    }
    match pick {
        Pick::Body(i) => {
            let e = &current.bodies[i];
            let base = baseline.and_then(|b| find(&b.bodies, e.id));
            codec::entity_bits(e, base, bounds)
        }
        Pick::Particle(i) => {
            let e = &current.particles[i];
            let base = baseline.and_then(|b| find(&b.particles, e.index));
            codec::entity_bits(e, base, bounds)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quiver_protocol::snapshot::quantize;

    fn body(id: u32, x: f64, moving: bool) -> BodyState {
        BodyState {
            id,
            position: quantize::position(DVec3::new(x, 0.5, 0.0)),
            orientation: quantize::orientation(quiver_physics::DQuat::IDENTITY),
            velocity: if moving { [256, 0, 0] } else { [0; 3] },
        }
    }

    fn world(n: u32, moving: bool) -> SnapshotBody {
        world_at(n, moving, 0)
    }

    /// `n` bodies 1 m apart along x, moved 1 cm per tick.
    fn world_at(n: u32, moving: bool, tick: u64) -> SnapshotBody {
        let shift = 0.01 * tick as f64;
        SnapshotBody {
            bodies: (0..n)
                .map(|i| body(i, f64::from(i) + shift, moving))
                .collect(),
            particles: vec![ParticleState::new(
                1000,
                DVec3::new(0.0, 1.0, 0.0),
                DVec3::ZERO,
            )],
        }
    }

    fn focus(radius: f64) -> Focus {
        Focus {
            avatar: Some((1000, DVec3::new(0.0, 1.0, 0.0))),
            interest_radius: radius,
        }
    }

    /// `view`'s choice from all of `state`, the avatar at (0, 1, 0) with an
    /// interest `radius` (0: none), within `budget_bits` if given.
    fn select_from(
        view: &mut ClientView,
        state: &SnapshotBody,
        radius: f64,
        budget_bits: Option<f64>,
    ) -> SnapshotBody {
        let bounds = codec::bounds_of(state);
        view.select(state, &bounds, &focus(radius), Visit::All, budget_bits)
    }

    #[test]
    fn without_a_budget_everything_moving_goes_and_held_state_does_not() {
        let mut view = ClientView::default();
        let state = world(10, true);
        let sent = select_from(&mut view, &state, 0.0, None);
        assert_eq!(sent.bodies.len(), 10);
        assert_eq!(sent.particles.len(), 1);
        view.record_sent(2, sent);
        view.acknowledge(2);
        // Nothing changed: only the avatar goes.
        let again = select_from(&mut view, &state, 0.0, None);
        assert!(again.bodies.is_empty());
        assert_eq!(again.particles.len(), 1);
    }

    #[test]
    fn unacknowledged_state_is_sent_again_and_acknowledged_state_is_not() {
        let mut view = ClientView::default();
        let state = world(3, false);
        let first = select_from(&mut view, &state, 0.0, None);
        assert_eq!(first.bodies.len(), 3);
        view.record_sent(2, first);
        // In flight: not sent again while no newer ack says it was lost.
        let waiting = select_from(&mut view, &state, 0.0, None);
        assert!(waiting.bodies.is_empty());
        view.record_sent(3, waiting);
        // The client acknowledges 3, not 2: snapshot 2 was lost.
        view.acknowledge(3);
        let resent = select_from(&mut view, &state, 0.0, None);
        assert_eq!(resent.bodies.len(), 3);
        view.record_sent(4, resent);
        view.acknowledge(4);
        assert!(select_from(&mut view, &state, 0.0, None).bodies.is_empty());
    }

    #[test]
    fn a_tight_budget_sends_the_nearest_first_and_the_rest_catch_up() {
        let mut view = ClientView::default();
        let state = world(200, true);
        let mut first_seen = vec![0u64; 200];
        for tick in 1..=40u64 {
            let sent = select_from(&mut view, &state, 0.0, Some(1500.0));
            assert!(sent.bodies.len() < 200);
            for b in &sent.bodies {
                if first_seen[b.id as usize] == 0 {
                    first_seen[b.id as usize] = tick;
                }
            }
            view.record_sent(tick, sent);
            view.acknowledge(tick);
        }
        assert!(first_seen.iter().all(|&t| t > 0), "{first_seen:?}");
        assert_eq!(first_seen[0], 1);
        assert!(first_seen[199] > first_seen[0]);
    }

    #[test]
    fn beyond_the_interest_radius_is_sent_rarely() {
        let mut view = ClientView::default();
        let mut far_sends = 0;
        let mut near_sends = 0;
        for tick in 1..=100u64 {
            let state = world_at(100, true, tick);
            let sent = select_from(&mut view, &state, 10.0, None);
            far_sends += sent.bodies.iter().filter(|b| b.id == 90).count();
            near_sends += sent.bodies.iter().filter(|b| b.id == 5).count();
            view.record_sent(tick, sent);
        }
        assert_eq!(near_sends, 100);
        assert!((1..=2).contains(&far_sends), "{far_sends}");
    }
}
