//! The snapshot encoder's second half: entities already planned (key,
//! whether the baseline has it, whether it changed, and its state's bits
//! written once into a [`BitStore`]) packed into parts of the wire format
//! [`super::codec`] describes.
//!
//! Splitting writing from packing is what makes encoding cheap: a state is
//! encoded once and copied by bit range, never counted and then written
//! again, and a sender that encodes the same states for many receivers
//! (a server) can write each state once for all of them.

use super::bits::{BitCounter, BitSink, BitStore, SLICE_PADDING, SliceWriter};
use super::fields::{Bounds, GAP};
use crate::codec::ProtocolError;

/// Most entities in one part.
pub const MAX_PART_ENTITIES: usize = u16::MAX as usize;

pub(crate) const KIND_BODIES: u32 = 0;
pub(crate) const KIND_PARTICLES: u32 = 1;

/// A part's header at most: baseline and bounds flags, the bounds.
const PART_HEADER_BITS: usize = 2 + 3 * 38;
/// Per section: its kind and the "another section follows" bit.
const SECTION_HEADER_BITS: usize = 2;
/// A section's bits before its entities: the count.
const FIXED_HEADER_BITS: usize = 16;

/// One entity as the encoder plans it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Planned {
    pub key: u32,
    /// The baseline has this key (its state is then a delta).
    pub in_baseline: bool,
    /// Its state differs from the baseline's (always, without one).
    pub changed: bool,
    /// Where its state's bits are in the plan's store (when changed).
    pub start: u32,
    pub bits: u32,
}

/// A snapshot ready to pack: its entities by kind, keys strictly
/// increasing, each changed one's state in `store`.
#[derive(Clone, Copy, Debug)]
pub struct Plan<'a> {
    pub bodies: &'a [Planned],
    pub particles: &'a [Planned],
    pub has_baseline: bool,
    /// Per kind (bodies, particles): the keys are exactly the baseline's.
    pub same_keys: [bool; 2],
    /// The box every full position was written within.
    pub bounds: Bounds,
    pub store: &'a BitStore,
}

/// A run of bodies or particles, measured and ready to write into a part.
#[derive(Clone, Copy, Debug)]
struct Section<'p> {
    kind: u32,
    run: &'p [Planned],
    /// The run's index within its kind.
    first: usize,
    same_keys: bool,
    /// The section's bits (without its kind and "more" bits).
    bits: usize,
    /// Whether the changed entities go by index (else a changed bit each).
    use_index: bool,
    /// Whether it holds an entity in full (whose position needs the bounds).
    needs_bounds: bool,
}

/// Packs `plan` into parts of at most `part_bytes` bytes each.
pub fn encode(plan: &Plan<'_>, part_bytes: usize) -> Result<Vec<Vec<u8>>, ProtocolError> {
    let packing = pack(plan, part_bytes)?;
    Ok((0..packing.parts())
        .map(|part| {
            let mut bytes = Vec::new();
            packing.write_part(part, &mut bytes);
            bytes
        })
        .collect())
}

/// A plan measured into parts: its sections, and which of them go in
/// each part. Each part's size is known before it is written, so a part
/// can go straight after its datagram's header, wherever that is.
#[derive(Debug)]
pub struct Packing<'p> {
    sections: Vec<Section<'p>>,
    /// Per part: the end of its sections in `sections` (each part's
    /// sections start where the one before ends).
    ends: Vec<usize>,
    has_baseline: bool,
    bounds: Bounds,
    store: &'p BitStore,
}

/// Measures `plan` into parts of at most `part_bytes` bytes each.
///
/// Each section is measured first and written straight into its part, so
/// an entity's bits are copied once, from the plan's store into the part.
pub fn pack<'p>(plan: &Plan<'p>, part_bytes: usize) -> Result<Packing<'p>, ProtocolError> {
    let budget = part_bytes.saturating_mul(8);
    let section_budget =
        budget.saturating_sub(PART_HEADER_BITS + SECTION_HEADER_BITS) + SECTION_HEADER_BITS;
    let entity_budget = section_budget - SECTION_HEADER_BITS;
    let mut sections = Vec::with_capacity(2);
    for (kind, entities) in [(KIND_BODIES, plan.bodies), (KIND_PARTICLES, plan.particles)] {
        let same_keys = plan.same_keys[kind as usize];
        let mut start = 0;
        while start < entities.len() {
            let section = next_section(
                kind,
                entities,
                start,
                plan.has_baseline,
                same_keys,
                entity_budget,
            )?;
            start += section.run.len();
            sections.push(section);
        }
    }
    if sections.is_empty() {
        // An empty world still sends one (empty) part per snapshot.
        sections.push(next_section(
            KIND_BODIES,
            &[],
            0,
            plan.has_baseline,
            plan.same_keys[0],
            entity_budget,
        )?);
    }
    // Pack consecutive sections into parts while they fit.
    let mut ends = Vec::with_capacity(1);
    let mut from = 0;
    while from < sections.len() {
        let mut used = sections[from].bits + SECTION_HEADER_BITS;
        let mut to = from + 1;
        while to < sections.len()
            && used + sections[to].bits + SECTION_HEADER_BITS <= section_budget
        {
            used += sections[to].bits + SECTION_HEADER_BITS;
            to += 1;
        }
        ends.push(to);
        from = to;
    }
    Ok(Packing {
        sections,
        ends,
        has_baseline: plan.has_baseline,
        bounds: plan.bounds,
        store: plan.store,
    })
}

impl Packing<'_> {
    /// How many parts the plan takes.
    pub fn parts(&self) -> usize {
        self.ends.len()
    }

    fn group(&self, part: usize) -> &[Section<'_>] {
        let from = part.checked_sub(1).map_or(0, |p| self.ends[p]);
        &self.sections[from..self.ends[part]]
    }

    /// Bytes of part `part` (< [`Packing::parts`]) as [`Packing::write_part`] writes it.
    pub fn part_len(&self, part: usize) -> usize {
        let group = self.group(part);
        let mut bits = 2;
        if group.iter().any(|s| s.needs_bounds) {
            let mut counter = BitCounter::default();
            self.bounds.write(&mut counter);
            bits += counter.bits;
        }
        bits += group
            .iter()
            .map(|s| s.bits + SECTION_HEADER_BITS)
            .sum::<usize>();
        bits.div_ceil(8)
    }

    /// Appends part `part` (< [`Packing::parts`]) to `out`: its
    /// [`Packing::part_len`] bytes.
    pub fn write_part(&self, part: usize, out: &mut Vec<u8>) {
        let group = self.group(part);
        let from = out.len();
        let len = self.part_len(part);
        out.resize(from + len + SLICE_PADDING, 0);
        let mut w = SliceWriter::new(&mut out[from..]);
        w.write_bool(self.has_baseline);
        let needs_bounds = group.iter().any(|s| s.needs_bounds);
        w.write_bool(needs_bounds);
        if needs_bounds {
            self.bounds.write(&mut w);
        }
        for (i, section) in group.iter().enumerate() {
            w.write(section.kind, 1);
            let at = w.bit_len();
            write_section(&mut w, section, self.has_baseline, self.store);
            debug_assert_eq!(w.bit_len() - at, section.bits, "a section as measured");
            w.write_bool(i + 1 < group.len());
        }
        debug_assert_eq!(w.bit_len().div_ceil(8), len, "a part as measured");
        out.truncate(from + len);
    }
}

fn gap_bits(gap: u32) -> usize {
    GAP.bits(gap)
}

/// The section of `entities` that starts at `start`: as many as fit
/// `budget` bits, measured (its bits, the smaller changed-entity encoding,
/// whether any entity goes in full and so needs the bounds).
fn next_section(
    kind: u32,
    entities: &[Planned],
    start: usize,
    has_baseline: bool,
    same_keys: bool,
    budget: usize,
) -> Result<Section<'_>, ProtocolError> {
    // Bits so far of: the header and keys, the changed-bit mode, the index mode.
    let mut fixed = FIXED_HEADER_BITS + usize::from(has_baseline) * 2;
    if same_keys {
        fixed += 32;
    }
    let mut by_bit = 0usize;
    let mut by_index = 16usize;
    let mut last_changed: Option<usize> = None;
    let mut needs_bounds = false;
    let mut end = start;
    while end < entities.len() && end - start < MAX_PART_ENTITIES {
        let plan = &entities[end];
        let mut key_bits = 0;
        if !same_keys {
            key_bits = if end == start {
                32
            } else {
                gap_bits(plan.key - entities[end - 1].key - 1)
            };
        }
        let state_bits = if plan.changed { plan.bits as usize } else { 0 };
        let bit = usize::from(has_baseline && plan.in_baseline) + state_bits;
        let mut index = 0;
        if has_baseline && plan.changed {
            let gap = end - last_changed.map_or(start, |l| l + 1);
            index = gap_bits(gap as u32) + state_bits;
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
            needs_bounds |= !has_baseline || !plan.in_baseline;
        }
        end += 1;
    }
    if end == start && start < entities.len() {
        return Err(ProtocolError::TooLarge {
            size: (FIXED_HEADER_BITS + 64 + entities[start].bits as usize).div_ceil(8),
            limit: budget / 8,
        });
    }
    let use_index = has_baseline && by_index < by_bit;
    Ok(Section {
        kind,
        run: &entities[start..end],
        first: start,
        same_keys,
        bits: fixed
            + if has_baseline {
                by_index.min(by_bit)
            } else {
                by_bit
            },
        use_index,
        needs_bounds,
    })
}

/// Writes a measured section's count, keys and entities.
fn write_section(
    w: &mut SliceWriter<'_>,
    section: &Section<'_>,
    has_baseline: bool,
    store: &BitStore,
) {
    let run = section.run;
    w.write(run.len() as u32, 16);
    if has_baseline {
        w.write_bool(section.same_keys);
    }
    if section.same_keys {
        w.write(section.first as u32, 32);
    } else {
        let mut previous: Option<u32> = None;
        for e in run {
            match previous {
                None => w.write(e.key, 32),
                Some(p) => GAP.write(w, e.key - p - 1),
            }
            previous = Some(e.key);
        }
    }
    let state = |w: &mut SliceWriter<'_>, e: &Planned| {
        w.append_range(store, e.start as usize, e.bits as usize);
    };
    if !has_baseline {
        for e in run {
            state(w, e);
        }
        return;
    }
    w.write_bool(section.use_index);
    if section.use_index {
        let changed = run.iter().filter(|e| e.changed).count();
        w.write(changed as u32, 16);
        let mut next = 0;
        for (i, e) in run.iter().enumerate() {
            if e.changed {
                GAP.write(w, (i - next) as u32);
                next = i + 1;
                state(w, e);
            }
        }
    } else {
        for e in run {
            match (e.in_baseline, e.changed) {
                // The changed bit and the state in one go.
                (true, true) => w.append_range_after_one(store, e.start as usize, e.bits as usize),
                (true, false) => w.write_bool(false),
                (false, true) => state(w, e),
                (false, false) => {}
            }
        }
    }
}
