//! Every entity's state bits, written once per snapshot for all clients:
//! in full (within the snapshot's bounds, which every client's parts then
//! carry) and as a delta against the snapshot before. A client that
//! acknowledged that snapshot (on a fast link, nearly all of them) has its
//! snapshot made of copies of these bits; only a delta against an older
//! baseline is written for the client alone.

use quiver_protocol::snapshot::bits::{BitStore, BitWriter};
use quiver_protocol::snapshot::codec;
use quiver_protocol::snapshot::fields::Bounds;

use super::snapshot::{EntityId, EntityState, Frame};

/// Where an entity's bits are in the store: start and length (`bits` 0:
/// none written).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Range {
    pub start: u32,
    pub bits: u32,
}

/// One snapshot's state bits.
#[derive(Debug)]
pub struct StateBits {
    pub bounds: Bounds,
    /// The seq of the snapshot the deltas are against (0: none).
    pub previous: u32,
    pub store: BitStore,
    /// Per entity: its state in full.
    full: Vec<Range>,
    /// Per entity: its delta against `previous`, when present in both and changed.
    delta: Vec<Range>,
    /// Per entity: its key in the codec (body id or particle index).
    keys: Vec<u32>,
    /// Per entity: whether it is present and moving (what every client's
    /// accumulators weigh it by, looked up once here).
    moving: Vec<bool>,
}

impl StateBits {
    /// The bits of `frame`, with deltas against `previous` (the snapshot
    /// before it, if kept).
    pub fn new(frame: &Frame, previous: Option<&Frame>) -> Self {
        let bounds = codec::bounds_of(&frame.state);
        let n = frame.entities();
        let mut full = vec![Range::default(); n];
        let mut delta = vec![Range::default(); n];
        let moving = (0..n as EntityId).map(|e| frame.is_moving(e)).collect();
        let keys = (0..n as EntityId)
            .map(|e| match frame.get(e) {
                Some(EntityState::Body(b)) => b.id,
                Some(EntityState::Particle(p)) => p.index,
                None => 0,
            })
            .collect();
        let mut w = BitWriter::with_capacity(n * 24);
        let range = |w: &mut BitWriter, write: &dyn Fn(&mut BitWriter)| {
            let start = w.bit_len();
            write(w);
            Range {
                start: start as u32,
                bits: (w.bit_len() - start) as u32,
            }
        };
        let previous = previous.filter(|p| p.entities() == n);
        for e in 0..n as EntityId {
            let Some(now) = frame.get(e) else { continue };
            full[e as usize] = range(&mut w, &|w| write(now, None, &bounds, w));
            let then = previous.and_then(|p| p.get(e));
            if let Some(then) = then.filter(|then| *then != now) {
                delta[e as usize] = range(&mut w, &|w| write(now, Some(then), &bounds, w));
            }
        }
        let mut store = BitStore::default();
        w.finish_into(&mut store);
        Self {
            bounds,
            previous: previous.map_or(0, |p| p.seq),
            store,
            full,
            delta,
            keys,
            moving,
        }
    }

    /// `e`'s full state.
    pub fn full(&self, e: EntityId) -> Range {
        self.full[e as usize]
    }

    /// `e`'s key in the codec, if present (a present entity's full state
    /// takes some bits).
    pub fn key(&self, e: EntityId) -> Option<u32> {
        (self.full[e as usize].bits > 0).then(|| self.keys[e as usize])
    }

    /// Whether `e` is present and moving.
    pub fn is_moving(&self, e: EntityId) -> bool {
        self.moving[e as usize]
    }

    /// `e`'s delta against snapshot `previous`, if written.
    pub fn delta(&self, e: EntityId) -> Option<Range> {
        Some(self.delta[e as usize]).filter(|r| r.bits > 0)
    }
}

/// Writes `now` as a delta against `then` (same kind), or in full.
pub fn write(
    now: EntityState<'_>,
    then: Option<EntityState<'_>>,
    bounds: &Bounds,
    w: &mut BitWriter,
) {
    match (now, then) {
        (EntityState::Body(now), Some(EntityState::Body(then))) => {
            codec::write_entity(now, Some(then), bounds, w)
        }
        (EntityState::Body(now), _) => codec::write_entity(now, None, bounds, w),
        (EntityState::Particle(now), Some(EntityState::Particle(then))) => {
            codec::write_entity(now, Some(then), bounds, w)
        }
        (EntityState::Particle(now), _) => codec::write_entity(now, None, bounds, w),
    }
}
