//! How one body or particle is written in a bit-packed snapshot: positions
//! relative to the snapshot's bounds, orientations as smallest three, and every
//! delta against a baseline in one of four size classes (zero, small, medium,
//! raw), so a resting component costs one bit and a moving one a few.

use super::bits::{BitReader, BitSink, bits_for};
use super::quantize::{ORIENTATION_BITS, ORIENTATION_LIMIT, SmallestThree};
use super::state::{BodyState, ParticleState};
use crate::codec::ProtocolError;

/// A prefix code for an unsigned number: `0` is zero; `10` then `small` bits
/// is 1..=2^small; `110` then `medium` bits is the next 2^medium; `111` then
/// `raw` bits is the number itself.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Classes {
    pub small: u32,
    pub medium: u32,
    pub raw: u32,
}

/// Position deltas (1/1024 m): small up to 16 mm, medium up to 0.5 m.
pub const POSITION_DELTA: Classes = Classes {
    small: 4,
    medium: 9,
    raw: 32,
};
/// Velocity deltas and values (1/256 m/s): small up to 6 cm/s, medium 2 m/s.
pub const VELOCITY_DELTA: Classes = Classes {
    small: 4,
    medium: 9,
    raw: 32,
};
/// Deltas of the three smaller orientation components (in lattice steps).
pub const ORIENTATION_DELTA: Classes = Classes {
    small: 3,
    medium: 6,
    raw: ORIENTATION_BITS + 1,
};
/// Gaps between consecutive ids or indices, less one.
pub const GAP: Classes = Classes {
    small: 2,
    medium: 8,
    raw: 32,
};

impl Classes {
    /// Bits [`Classes::write`] takes for `z`.
    #[inline]
    pub fn bits(self, z: u32) -> usize {
        let z = u64::from(z);
        if z == 0 {
            1
        } else if z <= 1 << self.small {
            2 + self.small as usize
        } else if z <= (1 << self.small) + (1 << self.medium) {
            3 + self.medium as usize
        } else {
            3 + self.raw as usize
        }
    }

    // PERF: inlined into every key gap and delta component a snapshot
    // writes, where a call costs about as much as the write.
    #[inline(always)]
    pub fn write(self, w: &mut impl BitSink, z: u32) {
        let z = u64::from(z);
        if z == 0 {
            w.write_bool(false);
        } else if z <= 1 << self.small {
            // The class and the value in one write (bits go least
            // significant first, so this is the two writes in turn).
            Self::write_after(w, 0b01, 2, z - 1, self.small);
        } else if z <= (1 << self.small) + (1 << self.medium) {
            Self::write_after(w, 0b011, 3, z - 1 - (1 << self.small), self.medium);
        } else {
            debug_assert!(
                bits_for(z) <= self.raw,
                "{z} does not fit {} bits",
                self.raw
            );
            w.write(0b111, 3);
            w.write(z as u32, self.raw);
        }
    }

    /// Writes `prefix` (`prefix_bits`) then `value` (`bits`).
    #[inline]
    fn write_after(w: &mut impl BitSink, prefix: u32, prefix_bits: u32, value: u64, bits: u32) {
        if prefix_bits + bits <= 32 {
            w.write(prefix | ((value as u32) << prefix_bits), prefix_bits + bits);
        } else {
            w.write(prefix, prefix_bits);
            w.write(value as u32, bits);
        }
    }

    pub fn read(self, r: &mut BitReader) -> Result<u32, ProtocolError> {
        if !r.read_bool()? {
            return Ok(0);
        }
        if !r.read_bool()? {
            return Ok(r.read(self.small)? + 1);
        }
        if !r.read_bool()? {
            return Ok(r.read(self.medium)? + 1 + (1 << self.small));
        }
        r.read(self.raw)
    }
}

fn zigzag32(v: i32) -> u32 {
    ((v << 1) ^ (v >> 31)) as u32
}

fn unzigzag32(z: u32) -> i32 {
    ((z >> 1) as i32) ^ -((z & 1) as i32)
}

fn write_delta3(w: &mut impl BitSink, classes: Classes, value: [i32; 3], base: [i32; 3]) {
    for k in 0..3 {
        classes.write(w, zigzag32(value[k].wrapping_sub(base[k])));
    }
}

fn read_delta3(
    r: &mut BitReader,
    classes: Classes,
    base: [i32; 3],
) -> Result<[i32; 3], ProtocolError> {
    let mut out = base;
    for slot in &mut out {
        *slot = slot.wrapping_add(unzigzag32(classes.read(r)?));
    }
    Ok(out)
}

/// A 3-vector field: one bit "same as the base", else three class-coded deltas.
fn write_field(w: &mut impl BitSink, classes: Classes, value: [i32; 3], base: [i32; 3]) {
    w.write_bool(value != base);
    if value != base {
        write_delta3(w, classes, value, base);
    }
}

fn read_field(
    r: &mut BitReader,
    classes: Classes,
    base: [i32; 3],
) -> Result<[i32; 3], ProtocolError> {
    if r.read_bool()? {
        read_delta3(r, classes, base)
    } else {
        Ok(base)
    }
}

/// The box every position of a snapshot lies in: a corner and, per axis, the
/// bits its offsets need (1 m across at 1/1024 m takes 10 bits).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Bounds {
    pub min: [i32; 3],
    pub bits: [u32; 3],
}

impl Bounds {
    pub fn of(positions: impl Iterator<Item = [i32; 3]>) -> Self {
        let mut min = [i32::MAX; 3];
        let mut max = [i32::MIN; 3];
        let mut any = false;
        for p in positions {
            any = true;
            for k in 0..3 {
                min[k] = min[k].min(p[k]);
                max[k] = max[k].max(p[k]);
            }
        }
        if !any {
            return Self {
                min: [0; 3],
                bits: [0; 3],
            };
        }
        let bits =
            std::array::from_fn(|k| bits_for((i64::from(max[k]) - i64::from(min[k])) as u64));
        Self { min, bits }
    }

    pub fn write(&self, w: &mut impl BitSink) {
        for k in 0..3 {
            w.write(self.min[k] as u32, 32);
            w.write(self.bits[k], 6);
        }
    }

    pub fn read(r: &mut BitReader) -> Result<Self, ProtocolError> {
        let mut b = Self {
            min: [0; 3],
            bits: [0; 3],
        };
        for k in 0..3 {
            b.min[k] = r.read(32)? as i32;
            b.bits[k] = r.read(6)?;
            if b.bits[k] > 32 {
                return Err(ProtocolError::Malformed {
                    what: "snapshot bounds",
                    reason: format!("{} bits for an axis", b.bits[k]),
                });
            }
        }
        Ok(b)
    }

    fn write_position(&self, w: &mut impl BitSink, p: [i32; 3]) {
        for k in 0..3 {
            w.write(p[k].wrapping_sub(self.min[k]) as u32, self.bits[k]);
        }
    }

    fn read_position(&self, r: &mut BitReader) -> Result<[i32; 3], ProtocolError> {
        let mut p = [0i32; 3];
        for k in 0..3 {
            let offset = i64::from(r.read(self.bits[k])?);
            p[k] = i32::try_from(i64::from(self.min[k]) + offset).map_err(|_| {
                ProtocolError::Malformed {
                    what: "snapshot position",
                    reason: "outside the quantised range".into(),
                }
            })?;
        }
        Ok(p)
    }
}

fn write_orientation(w: &mut impl BitSink, form: SmallestThree) {
    w.write(u32::from(form.largest), 2);
    for s in form.small {
        w.write(zigzag32(i32::from(s)), ORIENTATION_BITS);
    }
}

fn read_orientation(r: &mut BitReader) -> Result<SmallestThree, ProtocolError> {
    let largest = r.read(2)? as u8;
    let mut small = [0i16; 3];
    for slot in &mut small {
        *slot = small_component(unzigzag32(r.read(ORIENTATION_BITS)?))?;
    }
    Ok(SmallestThree { largest, small })
}

fn small_component(v: i32) -> Result<i16, ProtocolError> {
    if v.abs() > ORIENTATION_LIMIT {
        return Err(ProtocolError::Malformed {
            what: "snapshot orientation",
            reason: format!("component {v} is past ±{ORIENTATION_LIMIT}"),
        });
    }
    Ok(v as i16)
}

/// What the snapshot codec needs of a body or a particle state.
pub trait Entity: Copy + Eq {
    fn key(&self) -> u32;
    fn position(&self) -> [i32; 3];
    /// Whether [`write_full`](Entity::write_full) reproduces it exactly.
    fn is_encodable(&self) -> bool;
    fn write_full(&self, w: &mut impl BitSink, bounds: &Bounds);
    fn write_delta(&self, base: &Self, w: &mut impl BitSink);
    fn read_full(key: u32, r: &mut BitReader, bounds: &Bounds) -> Result<Self, ProtocolError>;
    fn read_delta(base: &Self, r: &mut BitReader) -> Result<Self, ProtocolError>;
}

impl Entity for BodyState {
    fn key(&self) -> u32 {
        self.id
    }

    fn position(&self) -> [i32; 3] {
        self.position
    }

    fn is_encodable(&self) -> bool {
        SmallestThree::of_quantised(self.orientation).is_some()
    }

    fn write_full(&self, w: &mut impl BitSink, bounds: &Bounds) {
        bounds.write_position(w, self.position);
        // Checked by `is_encodable` before any encoding starts.
        let form = SmallestThree::of_quantised(self.orientation).unwrap_or(SmallestThree {
            largest: 3,
            small: [0; 3],
        });
        write_orientation(w, form);
        write_field(w, VELOCITY_DELTA, self.velocity, [0; 3]);
    }

    fn write_delta(&self, base: &Self, w: &mut impl BitSink) {
        write_field(w, POSITION_DELTA, self.position, base.position);
        w.write_bool(self.orientation != base.orientation);
        if self.orientation != base.orientation {
            let now = SmallestThree::of_quantised(self.orientation);
            let then = SmallestThree::of_quantised(base.orientation);
            match (now, then) {
                (Some(now), Some(then)) if now.largest == then.largest => {
                    w.write_bool(true);
                    for k in 0..3 {
                        let d = i32::from(now.small[k]) - i32::from(then.small[k]);
                        ORIENTATION_DELTA.write(w, zigzag32(d));
                    }
                }
                (now, _) => {
                    w.write_bool(false);
                    write_orientation(
                        w,
                        now.unwrap_or(SmallestThree {
                            largest: 3,
                            small: [0; 3],
                        }),
                    );
                }
            }
        }
        write_field(w, VELOCITY_DELTA, self.velocity, base.velocity);
    }

    fn read_full(key: u32, r: &mut BitReader, bounds: &Bounds) -> Result<Self, ProtocolError> {
        let position = bounds.read_position(r)?;
        let orientation = read_orientation(r)?.expand();
        let velocity = read_field(r, VELOCITY_DELTA, [0; 3])?;
        Ok(Self {
            id: key,
            position,
            orientation,
            velocity,
        })
    }

    fn read_delta(base: &Self, r: &mut BitReader) -> Result<Self, ProtocolError> {
        let position = read_field(r, POSITION_DELTA, base.position)?;
        let orientation = if !r.read_bool()? {
            base.orientation
        } else if r.read_bool()? {
            let then = SmallestThree::of_quantised(base.orientation).ok_or_else(|| {
                ProtocolError::Malformed {
                    what: "snapshot orientation",
                    reason: "a delta against a baseline off the lattice".into(),
                }
            })?;
            let mut small = then.small;
            for slot in &mut small {
                let d = unzigzag32(ORIENTATION_DELTA.read(r)?);
                *slot = small_component(i32::from(*slot).saturating_add(d))?;
            }
            SmallestThree {
                largest: then.largest,
                small,
            }
            .expand()
        } else {
            read_orientation(r)?.expand()
        };
        let velocity = read_field(r, VELOCITY_DELTA, base.velocity)?;
        Ok(Self {
            id: base.id,
            position,
            orientation,
            velocity,
        })
    }
}

impl Entity for ParticleState {
    fn key(&self) -> u32 {
        self.index
    }

    fn position(&self) -> [i32; 3] {
        self.position
    }

    fn is_encodable(&self) -> bool {
        true
    }

    fn write_full(&self, w: &mut impl BitSink, bounds: &Bounds) {
        bounds.write_position(w, self.position);
        write_field(w, VELOCITY_DELTA, self.velocity, [0; 3]);
    }

    fn write_delta(&self, base: &Self, w: &mut impl BitSink) {
        write_field(w, POSITION_DELTA, self.position, base.position);
        write_field(w, VELOCITY_DELTA, self.velocity, base.velocity);
    }

    fn read_full(key: u32, r: &mut BitReader, bounds: &Bounds) -> Result<Self, ProtocolError> {
        let position = bounds.read_position(r)?;
        let velocity = read_field(r, VELOCITY_DELTA, [0; 3])?;
        Ok(Self {
            index: key,
            position,
            velocity,
        })
    }

    fn read_delta(base: &Self, r: &mut BitReader) -> Result<Self, ProtocolError> {
        Ok(Self {
            index: base.index,
            position: read_field(r, POSITION_DELTA, base.position)?,
            velocity: read_field(r, VELOCITY_DELTA, base.velocity)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::snapshot::bits::BitWriter;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn class_codes_round_trip(z in any::<u32>(), small in 0u32..8, medium in 8u32..16) {
            let classes = Classes { small, medium, raw: 32 };
            let mut w = BitWriter::new();
            classes.write(&mut w, z);
            let bytes = w.finish();
            let mut r = BitReader::new(&bytes);
            prop_assert_eq!(classes.read(&mut r).expect("decodes"), z);
        }
    }

    proptest! {
        #[test]
        fn counted_bits_are_written_bits(z in any::<u32>()) {
            for classes in [POSITION_DELTA, ORIENTATION_DELTA, GAP] {
                // Within what the raw class holds.
                let z = if classes.raw < 32 { z % (1 << classes.raw) } else { z };
                let mut w = BitWriter::new();
                classes.write(&mut w, z);
                prop_assert_eq!(w.bit_len(), classes.bits(z));
            }
        }
    }

    #[test]
    fn zero_costs_one_bit_and_small_deltas_a_few() {
        let mut w = BitWriter::new();
        POSITION_DELTA.write(&mut w, 0);
        assert_eq!(w.bit_len(), 1);
        POSITION_DELTA.write(&mut w, zigzag32(-7));
        assert_eq!(w.bit_len(), 1 + 2 + 4);
        POSITION_DELTA.write(&mut w, zigzag32(200));
        assert_eq!(w.bit_len(), 7 + 3 + 9);
    }

    #[test]
    fn bounds_cover_their_positions_in_few_bits() {
        let points = [[-1024, 0, 5], [30 * 1024, 3 * 1024, 5]];
        let b = Bounds::of(points.into_iter());
        assert_eq!(b.min, [-1024, 0, 5]);
        assert_eq!(b.bits, [15, 12, 0]);
        let mut w = BitWriter::new();
        for p in points {
            b.write_position(&mut w, p);
        }
        let bytes = w.finish();
        let mut r = BitReader::new(&bytes);
        for p in points {
            assert_eq!(b.read_position(&mut r).expect("in bounds"), p);
        }
    }
}
