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
/// Most looks' worth of gain an accumulator catches up when looked at
/// again (an entity looked at every `p` snapshots catches up `p` times
/// this many snapshots).
const MAX_CATCH_UP: u32 = 8;
/// Rings of equal area the interest radius is cut into: an entity's ring
/// says how often it is looked at when more are near than a client can be
/// sent ([`periods`]).
const RINGS: usize = 4;
/// Candidates a client looks at per snapshot under a budget, per entity the
/// budget fits: enough that the nearest and the most overdue still win the
/// budget as they would if every near entity were looked at.
const CANDIDATES_PER_FIT: f64 = 4.0;
/// Bits of a typical entity in a chosen snapshot (a moving avatar's delta
/// with its key): what says how many entities a budget fits.
const TYPICAL_ENTITY_BITS: f64 = 64.0;
/// The longest look period (snapshots) a ring gets, as a power of two.
const MAX_PERIOD_SHIFT: u32 = 6;
/// Bits a chosen entity costs beyond its state (key gap, changed bit): an
/// estimate, so the budget is filled to within a few entities.
const KEY_BITS: usize = 8;
/// The fewest bits an entity can take (a delta of a few changed fields, with
/// its key): bounds how many candidates a budget can hold.
const MIN_ENTITY_BITS: f64 = 16.0;
/// The share of what fits by the due entities' average estimate that is
/// taken unordered: low enough that it nearly always fits (when it does
/// not, all are ordered).
const FIT_GUESS: f64 = 0.9;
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
    /// The snapshot period ([`Frame::round`]) the accumulator was last
    /// advanced in.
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
    /// The due entities as [`urgency`] keys.
    due: Vec<u64>,
    /// One bit per entity: what is chosen, put in entity order.
    marks: Vec<u64>,
    /// The entities near the client: id, ring and squared distance.
    near: Vec<(EntityId, u32, f64)>,
    /// The rings of the interest radius last used.
    edges: Option<RingEdges>,
    /// The candidates of the grid query ([`InterestGrid::runs`]).
    runs: Vec<std::ops::Range<u32>>,
}

/// How often the entities of each ring are looked at (every `p` snapshots,
/// `p` a power of two) so that about `candidates` of the `rings` counts are
/// looked at per snapshot: the outer rings are slowed first, each ring at
/// most as often as the one inside it, so the nearest stay looked at every
/// snapshot as long as they can. An entity looked at every `p` snapshots
/// gains `p` snapshots' weight when looked at, so its share of the budget
/// stays what its weight gives it.
fn periods(rings: &[usize; RINGS], candidates: usize) -> [u32; RINGS] {
    let at = |shift: u32| {
        std::array::from_fn(|r| {
            let slower = shift.saturating_sub((RINGS - 1 - r) as u32);
            1u32 << slower.min(MAX_PERIOD_SHIFT)
        })
    };
    let mut shift = 0;
    loop {
        let p: [u32; RINGS] = at(shift);
        let expected: usize = (0..RINGS).map(|r| rings[r].div_ceil(p[r] as usize)).sum();
        if expected <= candidates || shift >= MAX_PERIOD_SHIFT + RINGS as u32 {
            return p;
        }
        shift += 1;
    }
}

/// `e` of accumulated `priority` (> 0) as a key that sorts the most urgent
/// first, and the lower entity first among equals: the order a budget is
/// filled in, sorted as plain integers.
fn urgency(priority: f32, e: EntityId) -> u64 {
    (u64::from(!priority.to_bits()) << 32) | u64::from(e)
}

/// The entity of an [`urgency`] key.
fn entity_of(key: u64) -> EntityId {
    key as EntityId
}

/// Puts `list` (distinct entities below `marks.len() * 64`) in increasing
/// order through `marks` (all clear, and left so): a bit per entity and
/// one pass over the words between the lowest and the highest, cheaper
/// than a sort for the few dozen entities of a client's snapshot.
fn in_entity_order(list: &mut Vec<EntityId>, marks: &mut [u64]) {
    if list.len() < 16 {
        list.sort_unstable();
        return;
    }
    let (mut low, mut high) = (usize::MAX, 0);
    for &e in list.iter() {
        let word = e as usize / 64;
        marks[word] |= 1 << (e % 64);
        low = low.min(word);
        high = high.max(word);
    }
    list.clear();
    for (w, word) in marks[low..=high].iter_mut().enumerate() {
        let mut bits = std::mem::take(word);
        while bits != 0 {
            list.push(((low + w) * 64) as EntityId + bits.trailing_zeros());
            bits &= bits - 1;
        }
    }
}

/// The estimated bits of `due`'s entities.
fn bits_of(due: &[u64], estimate: &impl Fn(EntityId) -> usize) -> usize {
    due.iter().map(|&key| estimate(entity_of(key))).sum()
}

/// Advances `slot`'s accumulator as its entity `e` is looked at in
/// snapshot period `round` (every `period` of the client's snapshots; `changed`: the snapshot its
/// state first appeared in; `squared`: its distance), queueing it in `due`
/// when it is due.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn advance(
    slot: &mut Slot,
    changed: u32,
    moving: bool,
    squared: Option<f64>,
    period: u32,
    round: u32,
    newest_ack: u32,
    e: EntityId,
    due: &mut Vec<u64>,
) {
    match slot.holding(changed, newest_ack) {
        Holding::Holds | Holding::InFlight => slot.priority = 0.0,
        Holding::Needs => {
            let gap = round
                .wrapping_sub(slot.looked)
                .clamp(1, MAX_CATCH_UP * period);
            slot.priority += weight(moving, squared) * gap as f32;
            if slot.priority >= DUE {
                due.push(urgency(slot.priority, e));
            }
        }
    }
    slot.looked = round;
}

/// The entity's ring of `squared` distance within `radius` (equal areas).
fn ring_of(squared: f64, radius: f64) -> u32 {
    let r = (squared / (radius * radius) * RINGS as f64) as usize;
    r.min(RINGS - 1) as u32
}

/// Where the rings of `radius` begin: the smallest squared distance
/// [`ring_of`] puts in each ring after the first, so that a near entity's
/// ring is a few comparisons, not a division. `ring_of` never decreases
/// as the distance grows (a division and a product, each rounded), and
/// non-negative doubles are ordered as their bits: a bisection over the
/// bits finds each edge exactly.
#[derive(Clone, Copy, Debug, PartialEq)]
struct RingEdges {
    radius: f64,
    starts: [f64; RINGS - 1],
}

impl RingEdges {
    fn new(radius: f64) -> Self {
        let starts = std::array::from_fn(|k| {
            let ring = k as u32 + 1;
            // `ring_of` is below `ring` at `low`, at least `ring` at `high`.
            let (mut low, mut high) = (0.0f64.to_bits(), f64::INFINITY.to_bits());
            while high - low > 1 {
                let mid = low + (high - low) / 2;
                if ring_of(f64::from_bits(mid), radius) >= ring {
                    high = mid;
                } else {
                    low = mid;
                }
            }
            f64::from_bits(high)
        });
        Self { radius, starts }
    }

    /// [`ring_of`] `squared` (not NaN) within the radius.
    #[inline]
    fn ring(&self, squared: f64) -> u32 {
        self.starts.iter().map(|&s| u32::from(squared >= s)).sum()
    }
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
    /// without one, everything. Under a budget, when more are near than a
    /// few times what it fits, the outer rings of the radius are looked at
    /// only every few snapshots ([`periods`]), so a client's cost follows
    /// what it can be sent, not how crowded it is. An entity's bits are
    /// estimated from `states` (its delta against the snapshot before when
    /// the client's baseline has it, else its full state).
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
        // The choices' rhythm (catching up, rings' turns, the far slice) is
        // the client's snapshots: one a period.
        let round = frame.round;
        let newest_ack = self.acked;
        let own = focus.avatar.map(|(e, _)| e);
        let mut tally = Tally {
            clients: 1,
            ..Tally::default()
        };
        let due = &mut scratch.due;
        due.clear();
        let slots = &mut self.slots;
        // Looks at `e` (every `period` snapshots; `squared`: its distance).
        let look = |slots: &mut [Slot], due: &mut Vec<u64>, e: EntityId, squared, period| {
            let (changed, moving) = (frame.changed(e), states.is_moving(e));
            advance(
                &mut slots[e as usize],
                changed,
                moving,
                squared,
                period,
                round,
                newest_ack,
                e,
                due,
            );
        };
        match (grid, focus.avatar) {
            (Some(grid), Some((_, centre))) => {
                let runs = &mut scratch.runs;
                grid.runs(centre, runs);
                let candidates = budget_bits.map_or(usize::MAX, |budget| {
                    let fits = budget / TYPICAL_ENTITY_BITS;
                    (fits * CANDIDATES_PER_FIT) as usize + 1
                });
                let bound: usize = runs.iter().map(|r| r.len()).sum();
                // No more can be near than are looked at per snapshot: all
                // are, every snapshot (what `periods` would give them), so
                // each is looked at as it is found, without its ring.
                let all = bound <= candidates;
                let near = &mut scratch.near;
                near.clear();
                let mut rings = [0; RINGS];
                let radius = grid.radius();
                let edges = match scratch.edges {
                    Some(edges) if edges.radius == radius => edges,
                    _ => *scratch.edges.insert(RingEdges::new(radius)),
                };
                grid.for_each_near_in(centre, runs, |e, squared| {
                    if Some(e) == own {
                        return;
                    }
                    if all {
                        tally.near += 1;
                        look(slots, due, e, Some(squared), 1);
                    } else {
                        let ring = edges.ring(squared);
                        rings[ring as usize] += 1;
                        near.push((e, ring, squared));
                    }
                });
                if all {
                    tally.looked += tally.near;
                }
                tally.near += near.len() as u64;
                let periods = periods(&rings, candidates);
                for &(e, ring, squared) in near.iter() {
                    let period = periods[ring as usize];
                    // Each entity in its turn: every `period` snapshots,
                    // the ring's entities spread over them.
                    if e.wrapping_add(round) & (period - 1) == 0 {
                        tally.looked += 1;
                        look(slots, due, e, Some(squared), period);
                    }
                }
                for e in far_slice(n, round) {
                    if Some(e) == own || frame.get(e).is_none() || grid.is_near(centre, e) {
                        continue;
                    }
                    tally.looked += 1;
                    let s = &mut slots[e as usize];
                    match s.holding(frame.changed(e), newest_ack) {
                        Holding::Holds | Holding::InFlight => s.priority = 0.0,
                        Holding::Needs => {
                            s.priority += DUE;
                            due.push(urgency(s.priority, e));
                        }
                    }
                    s.looked = round;
                }
            }
            _ => {
                let centre = focus.avatar.map(|(_, c)| c);
                for e in 0..n as EntityId {
                    if Some(e) == own {
                        continue;
                    }
                    if let Some(p) = frame.position(e) {
                        let squared = centre.map(|c| {
                            quiver_protocol::snapshot::quantize::position_from(p)
                                .distance_squared(c)
                        });
                        tally.near += 1;
                        tally.looked += 1;
                        look(slots, due, e, squared, 1);
                    }
                }
            }
        }
        tally.due = due.len() as u64;
        chosen.clear();
        if let Some(own) = own.filter(|&e| frame.get(e).is_some()) {
            chosen.push(own);
        }
        let slots = &self.slots;
        let estimate = |e: EntityId| {
            let delta = (newest_ack != 0 && slots[e as usize].acked == newest_ack)
                .then(|| states.delta(e))
                .flatten();
            KEY_BITS + delta.unwrap_or_else(|| states.full(e)).bits as usize
        };
        let own_bits = chosen.first().map_or(0, |&own| estimate(own));
        let due_bits = budget_bits.map_or(0, |_| bits_of(due, &estimate));
        match budget_bits {
            None => chosen.extend(due.iter().map(|&key| entity_of(key))),
            // Everything fits: the priority order cannot change what goes,
            // and is not worked out.
            Some(budget) if (own_bits + due_bits) as f64 <= budget => {
                chosen.extend(due.iter().map(|&key| entity_of(key)));
                tally.bits = (own_bits + due_bits) as u64;
            }
            Some(budget) => {
                // Only the most urgent can fit: order those, not all.
                let most = (budget / MIN_ENTITY_BITS) as usize + 1;
                if due.len() > most {
                    due.select_nth_unstable(most);
                    due.truncate(most);
                }
                let mut used = own_bits;
                // The most urgent that fit together all go, in whatever
                // order (every prefix of them fits too): guess how many
                // from the average estimate, and order only the rest.
                let mut skip = 0;
                let room = budget - used as f64;
                let guess = (FIT_GUESS * room / due_bits as f64 * due.len() as f64) as usize;
                if (1..due.len()).contains(&guess) {
                    due.select_nth_unstable(guess);
                    let bits = bits_of(&due[..guess], &estimate);
                    if (used + bits) as f64 <= budget {
                        chosen.extend(due[..guess].iter().map(|&key| entity_of(key)));
                        used += bits;
                        skip = guess;
                    }
                }
                let due = &mut due[skip..];
                // The budget is usually full within the first few times
                // what it fits of typical entities: order those first, and
                // the rest only if the budget is not full by then, which
                // goes through them in the same order a whole sort would.
                let left = budget - used as f64;
                let first =
                    ((left / TYPICAL_ENTITY_BITS) as usize + 2 * MAX_MISSES + 1).min(due.len());
                if due.len() > first {
                    due.select_nth_unstable(first);
                }
                due[..first].sort_unstable();
                let mut ordered = first;
                let mut misses = 0;
                let mut next = 0;
                while next < due.len() {
                    if next == ordered {
                        due[ordered..].sort_unstable();
                        ordered = due.len();
                    }
                    let e = entity_of(due[next]);
                    next += 1;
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
        let marks = &mut scratch.marks;
        marks.resize(n.div_ceil(64), 0);
        in_entity_order(chosen, marks);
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
    fn ring_edges_give_each_distance_the_ring_a_division_does() {
        for radius in [10.0, 13.7, 0.3, 250.0, 1.0e-3] {
            let edges = RingEdges::new(radius);
            let squared = radius * radius;
            let mut checked = 0;
            for k in 0..=RINGS as u32 {
                // Around each edge, bit by bit, and across the whole disc.
                let edge = squared * f64::from(k) / RINGS as f64;
                let around = (0..64u64)
                    .map(|i| f64::from_bits(edge.to_bits().wrapping_add(i).wrapping_sub(32)));
                let across = (0..=400).map(|i| squared * 1.2 * f64::from(i) / 400.0);
                for d in around.chain(across).filter(|d| *d >= 0.0 && !d.is_nan()) {
                    assert_eq!(edges.ring(d), ring_of(d, radius), "{d} in {radius}");
                    checked += 1;
                }
            }
            assert!(checked > 1000);
        }
    }

    #[test]
    fn the_outer_rings_slow_first_and_the_candidates_stay_bounded() {
        assert_eq!(periods(&[10; RINGS], 100), [1; RINGS]);
        assert_eq!(periods(&[125; RINGS], 200), [2, 4, 8, 16]);
        for (rings, candidates) in [([300, 0, 50, 900], 64), ([5, 80, 700, 3], 90)] {
            let p = periods(&rings, candidates);
            assert!(p.windows(2).all(|w| w[0] <= w[1]), "{p:?}");
            let looked: usize = (0..RINGS).map(|r| rings[r].div_ceil(p[r] as usize)).sum();
            assert!(looked <= candidates, "{rings:?}: {p:?} looks at {looked}");
        }
        // However crowded, each ring is looked at within its longest period.
        let p = periods(&[100_000; RINGS], 10);
        assert_eq!(p, [1 << MAX_PERIOD_SHIFT; RINGS]);
    }

    /// How often each of 400 moving bodies (all within the radius) is sent
    /// in 200 snapshots under a budget that fits a few dozen, looked at in
    /// rings (with a grid) or every one every snapshot (without).
    fn sends_in_a_crowd(rings: bool) -> Vec<u32> {
        let mut world = World::new(400);
        let mut view = ClientView::default();
        let budget = 1500.0;
        let candidates = (budget / TYPICAL_ENTITY_BITS * CANDIDATES_PER_FIT) as u64 + 1;
        let mut sends = vec![0u32; 400];
        for _ in 0..200 {
            let frame = world.snapshot(true);
            let tick = frame.tick;
            let grid = rings.then(|| InterestGrid::new(frame, 500.0));
            let focus = Focus {
                avatar: Some((400, DVec3::new(0.0, 1.0, 0.0))),
            };
            let states = StateBits::new(frame, None);
            let mut chosen = Vec::new();
            let tally = view.select(
                frame,
                grid.as_ref(),
                &focus,
                &states,
                Some(budget),
                &mut Scratch::default(),
                &mut chosen,
            );
            assert_eq!(tally.near, 400);
            if rings {
                assert!(tally.looked <= candidates, "{tally:?}");
            }
            assert!(tally.chosen < 60, "{tally:?}");
            view.record_sent(frame.seq, tick, &chosen);
            view.acknowledge(tick);
            for &e in chosen.iter().filter(|&&e| e < 400) {
                sends[e as usize] += 1;
            }
        }
        sends
    }

    #[test]
    fn a_crowd_looked_at_in_rings_gets_the_share_it_gets_looked_at_whole() {
        let (ringed, whole) = (sends_in_a_crowd(true), sends_in_a_crowd(false));
        assert!(ringed.iter().all(|&n| n > 0), "{ringed:?}");
        // Nearer goes more often (weight); each tenth of the crowd by
        // distance gets what it gets when every body is looked at every
        // snapshot, to within a fifth.
        let mean = |sends: &[u32], r: std::ops::Range<usize>| {
            let len = r.len() as f64;
            sends[r].iter().map(|&n| f64::from(n)).sum::<f64>() / len
        };
        assert!(mean(&ringed, 0..10) > 2.0 * mean(&ringed, 390..400));
        for tenth in 0..10 {
            let r = tenth * 40..tenth * 40 + 40;
            let (a, b) = (mean(&ringed, r.clone()), mean(&whole, r));
            assert!(
                (a - b).abs() <= 0.2 * b,
                "tenth {tenth}: {a} in rings, {b} whole\n{ringed:?}\n{whole:?}"
            );
        }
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
