//! The bit-packed snapshot: the world's quantised state, optionally as a delta
//! against a baseline snapshot the client acknowledged, split into parts that
//! each fit one datagram and decode alone (given the same baseline).
//!
//! A part holds one or more sections, each a run of bodies or of particles:
//!
//! ```text
//! part:    has_baseline:1  has_bounds:1  [bounds: 3 × (min:32 bits:6)]
//!          then sections, each  kind:1 section more:1
//! section: count:16
//! without a baseline: keys (first:32, then gaps−1 class-coded), every entity in full
//! with a baseline:    same_keys:1, then start:32 (the run is the baseline's
//!                     entities start..start+count) or the keys as above;
//!                     mode:1, then either one changed bit per entity (0 bits for
//!                     an entity the baseline lacks) or changed:16 and the
//!                     changed entities' index gaps; each changed entity as a
//!                     delta (or in full if the baseline lacks it)
//! ```
//!
//! Per part, the encoder picks whichever of the two changed-entity encodings is
//! smaller. Decoding against the same baseline gives the encoded state bit for
//! bit; every count is bounded and checked, and bad bits are errors.

use super::bits::{BitCounter, BitReader, BitSink, BitStore, BitWriter};
use super::fields::{Bounds, Entity, GAP};
use super::plan::{self, KIND_BODIES, Plan, Planned};
use super::state::{BodyState, ParticleState, SnapshotBody};
use crate::codec::ProtocolError;

pub use super::plan::MAX_PART_ENTITIES;

/// Encodes `current` into parts of at most `part_bytes` bytes each, against
/// `baseline` if given. Entities must be sorted by strictly increasing key.
pub fn encode(
    current: &SnapshotBody,
    baseline: Option<&SnapshotBody>,
    part_bytes: usize,
) -> Result<Vec<Vec<u8>>, ProtocolError> {
    check_sorted(&current.bodies)?;
    check_sorted(&current.particles)?;
    if let Some(b) = current.bodies.iter().find(|b| !b.is_encodable()) {
        return Err(invalid(format!(
            "body {} has an orientation off the smallest-three lattice",
            b.id
        )));
    }
    let bounds = bounds_of(current);
    let mut states = BitWriter::with_capacity(part_bytes);
    let bodies = plan_section(
        &current.bodies,
        baseline.map(|b| &b.bodies[..]),
        &bounds,
        &mut states,
    );
    let particles = plan_section(
        &current.particles,
        baseline.map(|b| &b.particles[..]),
        &bounds,
        &mut states,
    );
    let mut store = BitStore::default();
    states.finish_into(&mut store);
    plan::encode(
        &Plan {
            bodies: &bodies.0,
            particles: &particles.0,
            has_baseline: baseline.is_some(),
            same_keys: [bodies.1, particles.1],
            bounds,
            store: &store,
        },
        part_bytes,
    )
}

/// Each entity's plan (its state written into `states`), and whether its
/// keys are exactly the baseline's.
fn plan_section<E: Entity>(
    entities: &[E],
    baseline: Option<&[E]>,
    bounds: &Bounds,
    states: &mut BitWriter,
) -> (Vec<Planned>, bool) {
    let same_keys = baseline.is_some_and(|b| {
        b.len() == entities.len() && b.iter().zip(entities).all(|(x, y)| x.key() == y.key())
    });
    let mut next_base = 0;
    let plans = entities
        .iter()
        .map(|e| {
            // Both are sorted by key: walk the baseline alongside.
            let base = baseline.and_then(|b| {
                while next_base < b.len() && b[next_base].key() < e.key() {
                    next_base += 1;
                }
                b.get(next_base).filter(|x| x.key() == e.key())
            });
            let changed = base != Some(e);
            let start = states.bit_len();
            if changed {
                write_state(e, base, bounds, states);
            }
            Planned {
                key: e.key(),
                in_baseline: base.is_some(),
                changed,
                start: start as u32,
                bits: (states.bit_len() - start) as u32,
            }
        })
        .collect();
    (plans, same_keys)
}

/// Decodes one part against `baseline` (which must be the snapshot it was
/// encoded against: the header's baseline tick says which). The part's
/// entities are added to `out`.
pub fn decode_part(
    bytes: &[u8],
    baseline: Option<&SnapshotBody>,
    out: &mut SnapshotBody,
) -> Result<(), ProtocolError> {
    decode_part_against(
        bytes,
        baseline.map(|b| (&b.bodies[..], &b.particles[..])),
        out,
    )
}

/// [`decode_part`] against a baseline held as its two sorted runs (bodies,
/// particles), wherever its owner keeps them: a client that files each
/// snapshot's entities in arrays of its own need not copy them into a
/// [`SnapshotBody`] to delta against.
pub fn decode_part_against(
    bytes: &[u8],
    baseline: Option<(&[BodyState], &[ParticleState])>,
    out: &mut SnapshotBody,
) -> Result<(), ProtocolError> {
    let mut r = BitReader::new(bytes);
    let has_baseline = r.read_bool()?;
    if has_baseline != baseline.is_some() {
        return Err(invalid(format!(
            "a part {} a baseline, decoded {} one",
            if has_baseline { "needing" } else { "without" },
            if baseline.is_some() {
                "with"
            } else {
                "without"
            }
        )));
    }
    let bounds = if r.read_bool()? {
        Some(Bounds::read(&mut r)?)
    } else {
        None
    };
    loop {
        match r.read(1)? {
            KIND_BODIES => decode_section(
                &mut r,
                bounds.as_ref(),
                baseline.map(|b| b.0),
                &mut out.bodies,
            )?,
            _ => decode_section(
                &mut r,
                bounds.as_ref(),
                baseline.map(|b| b.1),
                &mut out.particles,
            )?,
        }
        if !r.read_bool()? {
            break;
        }
    }
    r.finish()
}

fn invalid(reason: String) -> ProtocolError {
    ProtocolError::Invalid {
        what: "snapshot",
        reason,
    }
}

fn check_sorted<E: Entity>(entities: &[E]) -> Result<(), ProtocolError> {
    match entities.windows(2).find(|w| w[0].key() >= w[1].key()) {
        Some(w) => Err(invalid(format!(
            "keys {} then {} are not strictly increasing",
            w[0].key(),
            w[1].key()
        ))),
        None => Ok(()),
    }
}

/// The box every position of `body` lies in.
pub fn bounds_of(body: &SnapshotBody) -> Bounds {
    Bounds::of(
        body.bodies
            .iter()
            .map(Entity::position)
            .chain(body.particles.iter().map(Entity::position)),
    )
}

/// Bits `e` takes in a part, as a delta against `base` or in full within
/// `bounds` (the encoder's own count, without the key or changed-bit overhead):
/// what a sender fitting entities into a budget weighs them by.
pub fn entity_bits<E: Entity>(e: &E, base: Option<&E>, bounds: &Bounds) -> usize {
    let mut counter = BitCounter::default();
    write_state(e, base, bounds, &mut counter);
    counter.bits
}

fn write_state<E: Entity>(e: &E, base: Option<&E>, bounds: &Bounds, w: &mut impl BitSink) {
    match base {
        Some(base) => e.write_delta(base, w),
        None => e.write_full(w, bounds),
    }
}

/// Writes `e`'s state (a delta against `base`, or in full within `bounds`)
/// into `w`: what a sender that plans its own entities writes into a plan's store.
pub fn write_entity<E: Entity>(e: &E, base: Option<&E>, bounds: &Bounds, w: &mut BitWriter) {
    write_state(e, base, bounds, w);
}

fn decode_section<E: Entity>(
    r: &mut BitReader,
    bounds: Option<&Bounds>,
    baseline: Option<&[E]>,
    out: &mut Vec<E>,
) -> Result<(), ProtocolError> {
    let count = r.read(16)? as usize;
    let same_keys = baseline.is_some() && r.read_bool()?;
    // The baseline entity of each key, `None` where the baseline lacks it.
    let mut keyed: Vec<(u32, Option<&E>)> = Vec::with_capacity(count.min(r.remaining()));
    if same_keys {
        let start = r.read(32)? as usize;
        let run = baseline
            .and_then(|b| b.get(start..start.saturating_add(count)))
            .ok_or_else(|| {
                invalid(format!(
                    "entities {start}.. +{count} are not in the baseline"
                ))
            })?;
        keyed.extend(run.iter().map(|e| (e.key(), Some(e))));
    } else {
        let mut previous: Option<u32> = None;
        for _ in 0..count {
            let key = match previous {
                None => r.read(32)?,
                Some(p) => p
                    .checked_add(GAP.read(r)?)
                    .and_then(|k| k.checked_add(1))
                    .ok_or_else(|| invalid("a key past u32".into()))?,
            };
            previous = Some(key);
            let base = baseline.and_then(|b| {
                b.binary_search_by_key(&key, Entity::key)
                    .ok()
                    .and_then(|j| b.get(j))
            });
            keyed.push((key, base));
        }
    }
    let full = |r: &mut BitReader, key: u32| {
        let bounds = bounds.ok_or_else(|| invalid(format!("entity {key} in full, no bounds")))?;
        E::read_full(key, r, bounds)
    };
    if baseline.is_none() {
        for (key, _) in keyed {
            out.push(full(r, key)?);
        }
        return Ok(());
    }
    let read = |r: &mut BitReader, key: u32, base: Option<&E>| match base {
        Some(base) => E::read_delta(base, r),
        None => full(r, key),
    };
    if r.read_bool()? {
        let changed = r.read(16)? as usize;
        if changed > count {
            return Err(invalid(format!("{changed} changed of {count}")));
        }
        let mut next = 0usize;
        for _ in 0..changed {
            let at = next.saturating_add(GAP.read(r)? as usize);
            let &(key, base) = keyed
                .get(at)
                .ok_or_else(|| invalid(format!("changed index {at} of {count}")))?;
            for &(k, b) in &keyed[next..at] {
                out.push(*b.ok_or_else(|| {
                    invalid(format!("entity {k} unchanged but not in the baseline"))
                })?);
            }
            out.push(read(r, key, base)?);
            next = at + 1;
        }
        for &(k, b) in &keyed[next..] {
            out.push(
                *b.ok_or_else(|| invalid(format!("entity {k} unchanged but not in the baseline")))?,
            );
        }
    } else {
        for (key, base) in keyed {
            let changed = base.is_none() || r.read_bool()?;
            match (changed, base) {
                (false, Some(b)) => out.push(*b),
                _ => out.push(read(r, key, base)?),
            }
        }
    }
    Ok(())
}
