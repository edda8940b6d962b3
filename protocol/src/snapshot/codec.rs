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

use super::bits::{BitCounter, BitReader, BitSink, BitWriter};
use super::fields::{Bounds, Entity, GAP};
use super::state::{BodyState, SnapshotBody};
use crate::codec::ProtocolError;

/// Most entities in one part.
pub const MAX_PART_ENTITIES: usize = u16::MAX as usize;

const KIND_BODIES: u32 = 0;
const KIND_PARTICLES: u32 = 1;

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
    let budget = part_bytes.saturating_mul(8);
    let section_budget =
        budget.saturating_sub(PART_HEADER_BITS + SECTION_HEADER_BITS) + SECTION_HEADER_BITS;
    let mut sections = encode_section(
        KIND_BODIES,
        &current.bodies,
        baseline.map(|b| &b.bodies[..]),
        &bounds,
        section_budget - SECTION_HEADER_BITS,
    )?;
    sections.extend(encode_section(
        KIND_PARTICLES,
        &current.particles,
        baseline.map(|b| &b.particles[..]),
        &bounds,
        section_budget - SECTION_HEADER_BITS,
    )?);
    if sections.is_empty() {
        // An empty world still sends one (empty) part per snapshot.
        let mut bits = BitWriter::new();
        let same_keys = baseline.is_some_and(|b| b.bodies.is_empty());
        let needs_bounds = write_section::<BodyState>(
            &mut bits,
            &[],
            &[],
            0..0,
            baseline.is_some(),
            same_keys,
            &bounds,
        );
        sections.push(Section {
            kind: KIND_BODIES,
            bits,
            needs_bounds,
        });
    }
    // Pack consecutive sections into parts while they fit.
    let mut groups: Vec<Vec<Section>> = Vec::new();
    let mut used = 0usize;
    for section in sections {
        let size = section.bits.bit_len() + SECTION_HEADER_BITS;
        match groups.last_mut() {
            Some(group) if used + size <= section_budget => {
                used += size;
                group.push(section);
            }
            _ => {
                used = size;
                groups.push(vec![section]);
            }
        }
    }
    Ok(groups
        .into_iter()
        .map(|group| {
            let mut w = BitWriter::new();
            w.write_bool(baseline.is_some());
            let needs_bounds = group.iter().any(|s| s.needs_bounds);
            w.write_bool(needs_bounds);
            if needs_bounds {
                bounds.write(&mut w);
            }
            let count = group.len();
            for (i, section) in group.into_iter().enumerate() {
                w.write(section.kind, 1);
                w.append(&section.bits);
                w.write_bool(i + 1 < count);
            }
            w.finish()
        })
        .collect())
}

/// A run of bodies or particles, ready to go into a part.
#[derive(Debug)]
struct Section {
    kind: u32,
    bits: BitWriter,
    /// Whether it holds an entity in full (whose position needs the bounds).
    needs_bounds: bool,
}

/// A part's header at most: baseline and bounds flags, the bounds.
const PART_HEADER_BITS: usize = 2 + 3 * 38;
/// Per section: its kind and the "another section follows" bit.
const SECTION_HEADER_BITS: usize = 2;

/// Decodes one part against `baseline` (which must be the snapshot it was
/// encoded against: the header's baseline tick says which). The part's
/// entities are added to `out`.
pub fn decode_part(
    bytes: &[u8],
    baseline: Option<&SnapshotBody>,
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
                baseline.map(|b| &b.bodies[..]),
                &mut out.bodies,
            )?,
            _ => decode_section(
                &mut r,
                bounds.as_ref(),
                baseline.map(|b| &b.particles[..]),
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

/// What the encoder decided for one entity.
#[derive(Clone, Copy, Debug)]
struct Plan<'a, E> {
    base: Option<&'a E>,
    changed: bool,
    /// Bits of its state (delta or full) when changed.
    bits: usize,
}

fn encode_section<E: Entity>(
    kind: u32,
    entities: &[E],
    baseline: Option<&[E]>,
    bounds: &Bounds,
    budget_bits: usize,
) -> Result<Vec<Section>, ProtocolError> {
    let same_keys = baseline.is_some_and(|b| {
        b.len() == entities.len() && b.iter().zip(entities).all(|(x, y)| x.key() == y.key())
    });
    let plans: Vec<Plan<E>> = entities
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let base = match baseline {
                None => None,
                Some(b) if same_keys => b.get(i),
                Some(b) => b
                    .binary_search_by_key(&e.key(), Entity::key)
                    .ok()
                    .and_then(|j| b.get(j)),
            };
            let changed = base != Some(e);
            let mut counter = BitCounter::default();
            if changed {
                write_state(e, base, bounds, &mut counter);
            }
            Plan {
                base,
                changed,
                bits: counter.bits,
            }
        })
        .collect();
    let mut sections = Vec::new();
    let mut start = 0;
    while start < entities.len() {
        let end = part_end(
            entities,
            &plans,
            start,
            baseline.is_some(),
            same_keys,
            budget_bits,
        )?;
        let mut bits = BitWriter::new();
        let needs_bounds = write_section(
            &mut bits,
            entities,
            &plans,
            start..end,
            baseline.is_some(),
            same_keys,
            bounds,
        );
        sections.push(Section {
            kind,
            bits,
            needs_bounds,
        });
        start = end;
    }
    Ok(sections)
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

/// A section's bits before its entities: the count.
const FIXED_HEADER_BITS: usize = 16;

fn gap_bits(gap: u32) -> usize {
    let mut c = BitCounter::default();
    GAP.write(&mut c, gap);
    c.bits
}

/// The end of the part that starts at `start`: as many entities as fit.
fn part_end<E: Entity>(
    entities: &[E],
    plans: &[Plan<E>],
    start: usize,
    has_baseline: bool,
    same_keys: bool,
    budget: usize,
) -> Result<usize, ProtocolError> {
    // Bits so far of: the header and keys, the changed-bit mode, the index mode.
    let mut fixed = FIXED_HEADER_BITS + usize::from(has_baseline) * 2;
    if same_keys {
        fixed += 32;
    }
    let mut by_bit = 0usize;
    let mut by_index = 16usize;
    let mut last_changed: Option<usize> = None;
    let mut end = start;
    while end < entities.len() && end - start < MAX_PART_ENTITIES {
        let plan = &plans[end];
        let mut key_bits = 0;
        if !same_keys {
            key_bits = if end == start {
                32
            } else {
                gap_bits(entities[end].key() - entities[end - 1].key() - 1)
            };
        }
        let bit = usize::from(has_baseline && plan.base.is_some()) + plan.bits;
        let mut index = 0;
        if has_baseline && plan.changed {
            let gap = end - last_changed.map_or(start, |l| l + 1);
            index = gap_bits(gap as u32) + plan.bits;
        }
        let total = fixed
            + key_bits
            + if has_baseline {
                (by_bit + bit).min(by_index + index)
            } else {
                by_bit + bit
            };
        if total > budget {
            break;
        }
        fixed += key_bits;
        by_bit += bit;
        by_index += index;
        if plan.changed {
            last_changed = Some(end);
        }
        end += 1;
    }
    if end == start && start < entities.len() {
        return Err(ProtocolError::TooLarge {
            size: (FIXED_HEADER_BITS + 64 + plans[start].bits).div_ceil(8),
            limit: budget / 8,
        });
    }
    Ok(end)
}

/// Writes a section's count, keys and entities; returns whether any entity
/// went in full (and so needs the bounds).
fn write_section<E: Entity>(
    w: &mut BitWriter,
    entities: &[E],
    plans: &[Plan<E>],
    range: std::ops::Range<usize>,
    has_baseline: bool,
    same_keys: bool,
    bounds: &Bounds,
) -> bool {
    let run = &entities[range.clone()];
    let plans = &plans[range.clone()];
    w.write(run.len() as u32, 16);
    if has_baseline {
        w.write_bool(same_keys);
    }
    if same_keys {
        w.write(range.start as u32, 32);
    } else {
        write_keys(w, run);
    }
    if !has_baseline {
        for e in run {
            e.write_full(w, bounds);
        }
        return !run.is_empty();
    }
    let changed: Vec<usize> = (0..run.len()).filter(|&i| plans[i].changed).collect();
    let by_bit: usize = plans
        .iter()
        .map(|p| usize::from(p.base.is_some()) + p.bits)
        .sum();
    let mut by_index = 16;
    let mut next = 0;
    for &i in &changed {
        by_index += gap_bits((i - next) as u32) + plans[i].bits;
        next = i + 1;
    }
    let use_index = by_index < by_bit;
    w.write_bool(use_index);
    if use_index {
        w.write(changed.len() as u32, 16);
        let mut next = 0;
        for &i in &changed {
            GAP.write(w, (i - next) as u32);
            next = i + 1;
            write_state(&run[i], plans[i].base, bounds, w);
        }
    } else {
        for (e, plan) in run.iter().zip(plans) {
            if plan.base.is_some() {
                w.write_bool(plan.changed);
            }
            if plan.changed {
                write_state(e, plan.base, bounds, w);
            }
        }
    }
    plans.iter().any(|p| p.changed && p.base.is_none())
}

fn write_keys<E: Entity>(w: &mut BitWriter, run: &[E]) {
    let mut previous: Option<u32> = None;
    for e in run {
        match previous {
            None => w.write(e.key(), 32),
            Some(p) => GAP.write(w, e.key() - p - 1),
        }
        previous = Some(e.key());
    }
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
