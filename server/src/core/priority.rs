//! What each client is sent, most urgent first: a priority accumulator per
//! entity per client (Glenn Fiedler, "State Synchronization").
//!
//! Every snapshot, each entity near the client's avatar that the client does
//! not already hold adds a weight to its accumulator: more for what moves
//! than for what has stopped, more the nearer it is. An entity is due once
//! its accumulator reaches 1; the due ones go in priority order while they
//! fit the snapshot's bit budget, the client's own avatar always, and a sent
//! entity's accumulator starts again from zero. So with room to spare every
//! moving entity near the client goes in every snapshot; under a tight
//! budget the urgent ones go now and the rest catch up. Entities beyond the
//! interest radius are looked at only in the snapshot's far slice
//! ([`super::interest::far_slice`]), and are due then if the client needs
//! them.
//!
//! The cost of a client's choice is proportional to what is near it, not to
//! the world: its state is flat arrays indexed by entity, and an entity is
//! only touched when looked at. An accumulator is advanced lazily, by the
//! snapshots since it was last looked at (an entity coming back into view
//! catches up at once, to a limit).
//!
//! An entity the client is known to hold (it acknowledged a snapshot that
//! carried the entity's current state) is not sent at all, and neither is
//! one on its way (in a snapshot newer than the client's newest ack): a
//! world at rest costs a client only its own avatar. Each snapshot is a
//! delta against the exact subset the client acknowledged, so both sides
//! decode against the same states. What was sent is kept as entity lists;
//! the states are the server's own snapshots ([`super::snapshot::Frame`]).

use std::collections::VecDeque;

use quiver_physics::DVec3;

use super::interest::{InterestGrid, far_slice};
use super::snapshot::{EntityId, Frame, Tally};
use super::states::StateBits;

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
/// Most snapshots of gain an accumulator catches up when looked at again.
const MAX_CATCH_UP: u32 = 8;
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
/// Snapshot numbers start at 1, so 0 is "never".
#[derive(Clone, Copy, Debug, Default)]
struct Slot {
    priority: f32,
    /// The snapshot the accumulator was last advanced in.
    looked: u32,
    /// The newest snapshot that carried it.
    sent: u32,
    /// The newest snapshot the client acknowledged that carried it.
    acked: u32,
}

/// What a client has of an entity's current state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Holding {
    /// It acknowledged a snapshot carrying this state.
    Holds,
    /// This state is on its way (sent after the newest acknowledged snapshot).
    InFlight,
    /// It needs it: changed since, or sent in a snapshot it did not acknowledge.
    Needs,
}

impl Slot {
    /// `changed`: the snapshot the entity's current state first appeared in.
    fn holding(&self, changed: u32, newest_ack: u32) -> Holding {
        if self.acked >= changed {
            Holding::Holds
        } else if self.sent >= changed && self.sent > newest_ack {
            Holding::InFlight
        } else {
            Holding::Needs
        }
    }
}

/// Where a client's interest lies.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Focus {
    /// The client's avatar (always sent) and its position.
    pub avatar: Option<(EntityId, DVec3)>,
}

fn weight(moving: bool, squared: Option<f64>) -> f32 {
    let base = if moving {
        MOVING_WEIGHT
    } else {
        STOPPED_WEIGHT
    };
    match squared {
        None => base,
        Some(squared) => base * (1.0 + 4.0 / (1.0 + squared / (NEAR_SCALE * NEAR_SCALE))) as f32,
    }
}

/// A snapshot as one client's view was sent it: its number, tick and entities.
#[derive(Debug)]
struct Flight {
    seq: u32,
    tick: u64,
    /// Increasing.
    entities: Vec<EntityId>,
}

/// The acknowledged snapshot a client's next delta is against.
#[derive(Clone, Copy, Debug)]
pub struct Baseline<'a> {
    pub seq: u32,
    pub tick: u64,
    /// The entities it carried, increasing.
    pub entities: &'a [EntityId],
}

/// Working memory of choosing, reused from client to client.
#[derive(Debug, Default)]
pub struct Scratch {
    due: Vec<(f32, EntityId)>,
}

/// The per-client state of the priority accumulator and of what the client
/// holds.
#[derive(Debug, Default)]
pub struct ClientView {
    /// Per entity.
    slots: Vec<Slot>,
    /// Snapshots sent, oldest first; the first is the acknowledged one once
    /// an ack arrived (the next delta's baseline).
    flights: VecDeque<Flight>,
    /// The newest acknowledged snapshot's number and tick.
    acked: u32,
    acked_tick: u64,
    /// Entity lists of flights gone, for the next ones.
    spare: Vec<Vec<EntityId>>,
}

impl ClientView {
    /// Files the client's newest acknowledged snapshot tick.
    pub fn acknowledge(&mut self, ack: u64) {
        if ack <= self.acked_tick {
            return;
        }
        self.acked_tick = ack;
        while self.flights.front().is_some_and(|f| f.tick < ack) {
            if let Some(gone) = self.flights.pop_front() {
                self.spare.push(gone.entities);
            }
        }
        let Some(flight) = self.flights.front() else {
            return;
        };
        if flight.tick != ack {
            return;
        }
        self.acked = flight.seq;
        for &e in &flight.entities {
            if let Some(slot) = self.slots.get_mut(e as usize) {
                slot.acked = slot.acked.max(flight.seq);
            }
        }
    }

    /// The acknowledged snapshot as sent, the baseline of the next delta.
    pub fn baseline(&self) -> Option<Baseline<'_>> {
        self.flights
            .front()
            .filter(|f| f.seq == self.acked && self.acked != 0)
            .map(|f| Baseline {
                seq: f.seq,
                tick: f.tick,
                entities: &f.entities,
            })
    }

    /// Whether the baseline ([`ClientView::baseline`]) carried `e`.
    pub fn in_baseline(&self, e: EntityId) -> bool {
        self.acked != 0
            && self
                .slots
                .get(e as usize)
                .is_some_and(|s| s.acked == self.acked)
    }

    /// The entities of `frame` this client gets now, into `chosen`
    /// (increasing): every due one in priority order while their estimated
    /// bits fit `budget_bits` (all of them without a budget), the own avatar
    /// always. Accumulators of the ones left out keep growing. With a
    /// `grid`, only what is near the avatar and the far slice are looked at;
    /// without one, everything. An entity's bits are estimated from `states`
    /// (its delta against the snapshot before when the client's baseline
    /// has it, else its full state).
    #[allow(clippy::too_many_arguments)]
    pub fn select(
        &mut self,
        frame: &Frame,
        grid: Option<&InterestGrid>,
        focus: &Focus,
        states: &StateBits,
        budget_bits: Option<f64>,
        scratch: &mut Scratch,
        chosen: &mut Vec<EntityId>,
    ) -> Tally {
        let n = frame.entities();
        if self.slots.len() != n {
            self.slots = vec![Slot::default(); n];
        }
        let seq = frame.seq;
        let newest_ack = self.acked;
        let own = focus.avatar.map(|(e, _)| e);
        let mut tally = Tally {
            clients: 1,
            ..Tally::default()
        };
        let mut near_count = 0;
        let due = &mut scratch.due;
        due.clear();
        let slots = &mut self.slots;
        let mut near = |e: EntityId, squared: Option<f64>| {
            if Some(e) == own {
                return;
            }
            near_count += 1;
            let s = &mut slots[e as usize];
            match s.holding(frame.changed(e), newest_ack) {
                Holding::Holds | Holding::InFlight => s.priority = 0.0,
                Holding::Needs => {
                    let gap = seq.wrapping_sub(s.looked).clamp(1, MAX_CATCH_UP);
                    s.priority += weight(frame.is_moving(e), squared) * gap as f32;
                    if s.priority >= DUE {
                        due.push((s.priority, e));
                    }
                }
            }
            s.looked = seq;
        };
        match (grid, focus.avatar) {
            (Some(grid), Some((_, centre))) => {
                grid.for_each_near(centre, |e, squared| near(e, Some(squared)));
                for e in far_slice(n, seq) {
                    if Some(e) == own || frame.get(e).is_none() || grid.is_near(centre, e) {
                        continue;
                    }
                    tally.looked += 1;
                    let s = &mut slots[e as usize];
                    match s.holding(frame.changed(e), newest_ack) {
                        Holding::Holds | Holding::InFlight => s.priority = 0.0,
                        Holding::Needs => {
                            s.priority += DUE;
                            due.push((s.priority, e));
                        }
                    }
                    s.looked = seq;
                }
            }
            _ => {
                let centre = focus.avatar.map(|(_, c)| c);
                for e in 0..n as EntityId {
                    if let Some(p) = frame.position(e) {
                        let squared = centre.map(|c| {
                            quiver_protocol::snapshot::quantize::position_from(p)
                                .distance_squared(c)
                        });
                        near(e, squared);
                    }
                }
            }
        }
        tally.near = near_count;
        tally.looked += near_count;
        tally.due = due.len() as u64;
        chosen.clear();
        if let Some(own) = own.filter(|&e| frame.get(e).is_some()) {
            chosen.push(own);
        }
        match budget_bits {
            None => chosen.extend(due.iter().map(|&(_, e)| e)),
            Some(budget) => {
                // Only the most urgent can fit: order those, not all.
                let most = (budget / MIN_ENTITY_BITS) as usize + 1;
                let order = |a: &(f32, EntityId), b: &(f32, EntityId)| {
                    b.0.total_cmp(&a.0).then(a.1.cmp(&b.1))
                };
                if due.len() > most {
                    due.select_nth_unstable_by(most, order);
                    due.truncate(most);
                }
                due.sort_unstable_by(order);
                let slots = &self.slots;
                let estimate = |e: EntityId| {
                    let delta = (newest_ack != 0 && slots[e as usize].acked == newest_ack)
                        .then(|| states.delta(e))
                        .flatten();
                    KEY_BITS + delta.unwrap_or_else(|| states.full(e)).bits as usize
                };
                let mut used = chosen.first().map_or(0, |&own| estimate(own));
                let mut misses = 0;
                for &(_, e) in due.iter() {
                    let bits = estimate(e);
                    if (used + bits) as f64 > budget {
                        // Smaller ones may still fit; stop looking soon.
                        misses += 1;
                        if misses > MAX_MISSES {
                            break;
                        }
                        continue;
                    }
                    used += bits;
                    chosen.push(e);
                }
                tally.bits = used as u64;
            }
        }
        tally.chosen = chosen.len() as u64;
        // The codec wants keys in increasing order: entity order.
        chosen.sort_unstable();
        tally
    }

    /// The newest snapshot sent to the client: its tick and entities
    /// (increasing).
    pub fn last_sent(&self) -> Option<(u64, &[EntityId])> {
        self.flights.back().map(|f| (f.tick, f.entities.as_slice()))
    }

    /// Notes that `chosen` went to the client as snapshot `seq` at `tick`.
    pub fn record_sent(&mut self, seq: u32, tick: u64, chosen: &[EntityId]) {
        for &e in chosen {
            if let Some(s) = self.slots.get_mut(e as usize) {
                s.priority = 0.0;
                s.sent = seq;
            }
        }
        let mut entities = self.spare.pop().unwrap_or_default();
        entities.clear();
        entities.extend_from_slice(chosen);
        self.flights.push_back(Flight {
            seq,
            tick,
            entities,
        });
        while self.flights.len() > IN_FLIGHT {
            if let Some(gone) = self.flights.pop_front() {
                self.spare.push(gone.entities);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::snapshot::SnapshotLayout;
    use quiver_protocol::datagram::{BodyState, ParticleState, SnapshotBody};
    use quiver_protocol::snapshot::quantize;

    const AVATAR: u32 = 1000;

    fn body(id: u32, x: f64, moving: bool) -> BodyState {
        BodyState {
            id,
            position: quantize::position(DVec3::new(x, 0.5, 0.0)),
            orientation: quantize::orientation(quiver_physics::DQuat::IDENTITY),
            velocity: if moving { [256, 0, 0] } else { [0; 3] },
        }
    }

    /// `n` bodies 1 m apart along x and the avatar particle at (0, 1, 0).
    struct World {
        layout: SnapshotLayout,
        previous: Option<Frame>,
        seq: u32,
    }

    impl World {
        fn new(n: u32) -> Self {
            Self {
                layout: SnapshotLayout::from_keys((0..n).collect(), vec![AVATAR]),
                previous: None,
                seq: 0,
            }
        }

        /// The next snapshot: the bodies moved 1 cm per tick, or at rest.
        fn snapshot(&mut self, moving: bool) -> &Frame {
            self.seq += 1;
            let n = self.layout.entities() as u32 - 1;
            let shift = if moving {
                0.01 * f64::from(self.seq)
            } else {
                0.0
            };
            let state = SnapshotBody {
                bodies: (0..n)
                    .map(|i| body(i, f64::from(i) + shift, moving))
                    .collect(),
                particles: vec![ParticleState::new(
                    AVATAR,
                    DVec3::new(0.0, 1.0, 0.0),
                    DVec3::ZERO,
                )],
            };
            let frame = self.layout.frame(
                self.seq,
                u64::from(self.seq) * 2,
                0.0,
                state,
                self.previous.as_ref(),
            );
            self.previous = Some(frame);
            self.previous.as_ref().expect("just set")
        }
    }

    /// `view`'s choice from all of `frame`, the avatar at (0, 1, 0) with an
    /// interest `radius` (0: none), within `budget_bits` if given; recorded
    /// as sent. Returns the body ids chosen and whether the avatar was.
    fn choose(
        view: &mut ClientView,
        frame: &Frame,
        radius: f64,
        budget_bits: Option<f64>,
    ) -> (Vec<u32>, bool) {
        let avatar = frame.entities() as EntityId - 1;
        let grid = (radius > 0.0).then(|| InterestGrid::new(frame, radius));
        let focus = Focus {
            avatar: Some((avatar, DVec3::new(0.0, 1.0, 0.0))),
        };
        let states = StateBits::new(frame, None);
        let mut chosen = Vec::new();
        view.select(
            frame,
            grid.as_ref(),
            &focus,
            &states,
            budget_bits,
            &mut Scratch::default(),
            &mut chosen,
        );
        view.record_sent(frame.seq, frame.tick, &chosen);
        let bodies = chosen.iter().copied().filter(|&e| e != avatar).collect();
        (bodies, chosen.contains(&avatar))
    }

    #[test]
    fn without_a_budget_everything_moving_goes_and_held_state_does_not() {
        let mut world = World::new(10);
        let mut view = ClientView::default();
        let frame = world.snapshot(true);
        let (sent, avatar) = choose(&mut view, frame, 0.0, None);
        assert_eq!((sent.len(), avatar), (10, true));
        view.acknowledge(frame.tick);
        // Nothing changed: only the avatar goes.
        world.snapshot(false);
        let frame = world.snapshot(false);
        let (first_rest, _) = choose(&mut view, frame, 0.0, None);
        assert_eq!(first_rest.len(), 10, "the resting state is new");
        view.acknowledge(frame.tick);
        let frame = world.snapshot(false);
        let (again, avatar) = choose(&mut view, frame, 0.0, None);
        assert!(again.is_empty() && avatar, "{again:?}");
    }

    #[test]
    fn unacknowledged_state_is_sent_again_and_acknowledged_state_is_not() {
        let mut world = World::new(3);
        let mut view = ClientView::default();
        let first = world.snapshot(false);
        let first_tick = first.tick;
        assert_eq!(choose(&mut view, first, 0.0, None).0.len(), 3);
        // In flight: not sent again while no newer ack says it was lost.
        let waiting = world.snapshot(false);
        let waiting_tick = waiting.tick;
        assert!(choose(&mut view, waiting, 0.0, None).0.is_empty());
        // The client acknowledges the second, not the first: it was lost.
        assert!(waiting_tick > first_tick);
        view.acknowledge(waiting_tick);
        let resent = world.snapshot(false);
        let resent_tick = resent.tick;
        assert_eq!(choose(&mut view, resent, 0.0, None).0.len(), 3);
        view.acknowledge(resent_tick);
        assert!(
            choose(&mut view, world.snapshot(false), 0.0, None)
                .0
                .is_empty()
        );
    }

    #[test]
    fn a_tight_budget_sends_the_nearest_first_and_the_rest_catch_up() {
        let mut world = World::new(200);
        let mut view = ClientView::default();
        let mut first_seen = vec![0u32; 200];
        for round in 1..=40u32 {
            let frame = world.snapshot(true);
            let tick = frame.tick;
            let (sent, avatar) = choose(&mut view, frame, 0.0, Some(1500.0));
            assert!(avatar && sent.len() < 200);
            for b in sent {
                if first_seen[b as usize] == 0 {
                    first_seen[b as usize] = round;
                }
            }
            view.acknowledge(tick);
        }
        assert!(first_seen.iter().all(|&t| t > 0), "{first_seen:?}");
        assert_eq!(first_seen[0], 1);
        assert!(first_seen[199] > first_seen[0]);
    }

    #[test]
    fn beyond_the_interest_radius_is_sent_rarely() {
        let mut world = World::new(400);
        let mut view = ClientView::default();
        let (mut far_sends, mut near_sends) = (0, 0);
        for _ in 0..100 {
            let frame = world.snapshot(true);
            let (sent, _) = choose(&mut view, frame, 10.0, None);
            far_sends += sent.iter().filter(|&&b| b == 300).count();
            near_sends += sent.iter().filter(|&&b| b == 5).count();
        }
        assert_eq!(near_sends, 100);
        // 401 entities in slices of 32: looked at every 13 snapshots.
        assert!((7..=8).contains(&far_sends), "{far_sends}");
    }
}
