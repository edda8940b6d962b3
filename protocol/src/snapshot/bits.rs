//! A bit writer and reader for the bit-packed snapshot encoding: values of 1 to
//! 32 bits, least significant bit first, packed into bytes. The reader never
//! reads past its slice: running out is an error, not a panic.

use crate::codec::ProtocolError;

/// Where bits go: a [`BitWriter`], or a [`BitCounter`] that only counts them
/// (the encoder sizes datagram parts with the same code that writes them).
pub trait BitSink {
    /// Writes the low `bits` bits of `value` (`bits` in 0..=32).
    fn write(&mut self, value: u32, bits: u32);

    fn write_bool(&mut self, value: bool) {
        self.write(u32::from(value), 1);
    }
}

/// Counts bits instead of writing them.
#[derive(Clone, Copy, Debug, Default)]
pub struct BitCounter {
    pub bits: usize,
}

impl BitSink for BitCounter {
    fn write(&mut self, _value: u32, bits: u32) {
        self.bits += bits as usize;
    }
}

/// Packs values of up to 32 bits into bytes, 64 bits at a time.
#[derive(Clone, Debug, Default)]
pub struct BitWriter {
    bytes: Vec<u8>,
    /// Bits not yet in `bytes`: the low `scratch_bits` (fewer than 64).
    scratch: u64,
    scratch_bits: u32,
}

impl BitWriter {
    pub fn new() -> Self {
        Self::default()
    }

    /// A writer with room for `bytes` bytes before it grows.
    pub fn with_capacity(bytes: usize) -> Self {
        Self {
            bytes: Vec::with_capacity(bytes),
            ..Self::default()
        }
    }

    /// Bits written so far.
    pub fn bit_len(&self) -> usize {
        self.bytes.len() * 8 + self.scratch_bits as usize
    }

    /// Forgets everything written, keeping the memory.
    pub fn clear(&mut self) {
        self.bytes.clear();
        self.scratch = 0;
        self.scratch_bits = 0;
    }

    /// Appends every bit `other` wrote.
    pub fn append(&mut self, other: &BitWriter) {
        let whole = other.bytes.len() / 4 * 4;
        for chunk in other.bytes[..whole].chunks_exact(4) {
            self.write(
                u32::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]),
                32,
            );
        }
        for &byte in &other.bytes[whole..] {
            self.write(u32::from(byte), 8);
        }
        if other.scratch_bits > 0 {
            self.write_wide(other.scratch, other.scratch_bits);
        }
    }

    /// Appends `len` bits of `store` from bit `start` (what another writer
    /// wrote there), 64 at a time: an entity's state is mostly one copy.
    #[inline]
    pub fn append_range(&mut self, store: &BitStore, start: usize, len: usize) {
        let mut at = start;
        let end = start + len;
        while at < end {
            let take = (end - at).min(64) as u32;
            self.write_wide(store.read_wide_at(at, take), take);
            at += take as usize;
        }
    }

    /// Writes the low `bits` (1 to 64) bits of `value`.
    #[inline]
    fn write_wide(&mut self, value: u64, bits: u32) {
        debug_assert!((1..=64).contains(&bits), "1 to 64 bits at a time");
        let masked = value & (u64::MAX >> (64 - bits));
        self.scratch |= masked << self.scratch_bits;
        let total = self.scratch_bits + bits;
        if total >= 64 {
            self.bytes.extend_from_slice(&self.scratch.to_le_bytes());
            // What did not fit above the scratch's old bits (none when it
            // was empty: two shifts, as one by 64 would overflow).
            self.scratch = (masked >> 1) >> (63 - self.scratch_bits);
            self.scratch_bits = total - 64;
        } else {
            self.scratch_bits = total;
        }
    }

    /// The bytes, the last one padded with zero bits.
    pub fn finish(mut self) -> Vec<u8> {
        self.flush_all();
        self.bytes
    }

    /// What was written, as a store that ranges can be copied from; the
    /// writer is empty afterwards and `store`'s memory is reused.
    pub fn finish_into(&mut self, store: &mut BitStore) {
        self.flush_all();
        store.bytes.clear();
        store.bytes.extend_from_slice(&self.bytes);
        // Padding so that a read of up to 16 bytes never runs off the end.
        store.bytes.extend_from_slice(&[0; STORE_PADDING]);
        self.clear();
    }

    fn flush_all(&mut self) {
        while self.scratch_bits > 0 {
            self.bytes.push(self.scratch as u8);
            self.scratch >>= 8;
            self.scratch_bits = self.scratch_bits.saturating_sub(8);
        }
        self.scratch = 0;
    }
}

impl BitSink for BitWriter {
    /// Higher bits of `value` than `bits` are ignored.
    #[inline]
    fn write(&mut self, value: u32, bits: u32) {
        debug_assert!(bits <= 32, "at most 32 bits at a time");
        if bits == 0 {
            return;
        }
        self.write_wide(u64::from(value), bits);
    }
}

/// Zero bytes after a [`BitStore`]'s bits: a 64-bit read at any bit needs
/// up to 9 bytes from its first, read as 16.
const STORE_PADDING: usize = 16;

/// Finished bits that ranges are copied out of ([`BitWriter::append_range`]).
#[derive(Clone, Debug, Default)]
pub struct BitStore {
    /// The bits, then [`STORE_PADDING`] bytes of zero padding.
    bytes: Vec<u8>,
}

impl BitStore {
    /// `bits` (1 to 64) bits from bit `at`, in the low bits (the higher
    /// ones are whatever follows; [`BitWriter::write_wide`] masks them).
    #[inline]
    fn read_wide_at(&self, at: usize, bits: u32) -> u64 {
        debug_assert!((1..=64).contains(&bits));
        let byte = at / 8;
        let word = match self.bytes.get(byte..byte + 16) {
            Some(b) => {
                let mut w = [0u8; 16];
                w.copy_from_slice(b);
                u128::from_le_bytes(w)
            }
            None => 0,
        };
        (word >> (at % 8)) as u64
    }

    /// At least 57 bits from bit `at`, in the low bits (the higher ones are
    /// whatever follows): one 8-byte load, the padding keeping it in range.
    #[inline(always)]
    fn read_word_at(&self, at: usize) -> u64 {
        let byte = at / 8;
        let word = match self.bytes.get(byte..byte + 8) {
            Some(b) => u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
            None => 0,
        };
        word >> (at % 8)
    }
}

/// Bytes a [`SliceWriter`] needs after the last one it fills: each write
/// is one 8-byte word.
pub const SLICE_PADDING: usize = 8;

/// Bits the [`SliceWriter`] places at once: a 64-bit word at any bit
/// offset within its first byte holds 57.
const PLACE_BITS: u32 = 56;

/// Writes bits, least significant first, into zero bytes sized beforehand
/// (a measured part, and [`SLICE_PADDING`] more): each write ORs one
/// unaligned word at the next bit, so the writer's whole state is that
/// bit, and nothing is flushed, checked for room or grown.
#[derive(Debug)]
pub struct SliceWriter<'a> {
    bytes: &'a mut [u8],
    at: usize,
}

impl<'a> SliceWriter<'a> {
    /// A writer at the start of `bytes` (all zero).
    pub fn new(bytes: &'a mut [u8]) -> Self {
        Self { bytes, at: 0 }
    }

    /// Bits written so far.
    pub fn bit_len(&self) -> usize {
        self.at
    }

    /// Places the low `bits` (0 to [`PLACE_BITS`]) of `value`.
    #[inline(always)]
    fn place(&mut self, value: u64, bits: u32) {
        debug_assert!(bits <= PLACE_BITS);
        let masked = value & !(u64::MAX << bits);
        let byte = self.at / 8;
        let word = &mut self.bytes[byte..byte + 8];
        let old = u64::from_le_bytes([
            word[0], word[1], word[2], word[3], word[4], word[5], word[6], word[7],
        ]);
        word.copy_from_slice(&(old | (masked << (self.at % 8))).to_le_bytes());
        self.at += bits as usize;
    }

    /// Appends `len` bits of `store` from bit `start`, [`PLACE_BITS`] at a time.
    #[inline]
    pub fn append_range(&mut self, store: &BitStore, start: usize, len: usize) {
        let mut at = start;
        let end = start + len;
        while at < end {
            let take = (end - at).min(PLACE_BITS as usize) as u32;
            self.place(store.read_word_at(at), take);
            at += take as usize;
        }
    }
}

impl SliceWriter<'_> {
    /// A set bit, then [`SliceWriter::append_range`]: the bit goes in with
    /// the range's first bits.
    #[inline]
    pub fn append_range_after_one(&mut self, store: &BitStore, start: usize, len: usize) {
        let first = len.min(PLACE_BITS as usize - 1);
        self.place((store.read_word_at(start) << 1) | 1, first as u32 + 1);
        self.append_range(store, start + first, len - first);
    }
}

impl BitSink for SliceWriter<'_> {
    /// Higher bits of `value` than `bits` are ignored.
    #[inline(always)]
    fn write(&mut self, value: u32, bits: u32) {
        debug_assert!(bits <= 32, "at most 32 bits at a time");
        self.place(u64::from(value), bits);
    }
}

/// Reads what a [`BitWriter`] wrote.
#[derive(Clone, Debug)]
pub struct BitReader<'a> {
    bytes: &'a [u8],
    /// The next bit to read, counted from the start.
    position: usize,
}

impl<'a> BitReader<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        Self { bytes, position: 0 }
    }

    /// Bits left to read (including the final byte's padding).
    pub fn remaining(&self) -> usize {
        (self.bytes.len() * 8).saturating_sub(self.position)
    }

    /// Reads `bits` bits (0..=32).
    pub fn read(&mut self, bits: u32) -> Result<u32, ProtocolError> {
        if bits > 32 {
            return Err(malformed(format!("a field of {bits} bits")));
        }
        if bits as usize > self.remaining() {
            return Err(malformed(format!(
                "{bits} bits wanted at bit {}, {} left",
                self.position,
                self.remaining()
            )));
        }
        let start = self.position / 8;
        let offset = self.position % 8;
        // PERF: a field of up to 32 bits at any offset lies within 5 bytes:
        // one little-endian word load where 8 bytes are left (a client
        // decodes every field of tens of snapshots a second), byte by byte
        // at the end of the part. Bits are filed lowest first either way.
        let word = match self.bytes.get(start..start + 8) {
            Some(b) => u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
            None => self.bytes[start.min(self.bytes.len())..]
                .iter()
                .rev()
                .fold(0u64, |word, &byte| (word << 8) | u64::from(byte)),
        };
        self.position += bits as usize;
        Ok(((word >> offset) & ((1u64 << bits) - 1)) as u32)
    }

    pub fn read_bool(&mut self) -> Result<bool, ProtocolError> {
        Ok(self.read(1)? == 1)
    }

    /// Checks that only the zero padding of the last byte is left.
    pub fn finish(self) -> Result<(), ProtocolError> {
        let left = self.remaining();
        if left >= 8 {
            return Err(ProtocolError::Trailing {
                what: "snapshot bits",
                extra: left / 8,
            });
        }
        Ok(())
    }
}

fn malformed(reason: String) -> ProtocolError {
    ProtocolError::Malformed {
        what: "snapshot bits",
        reason,
    }
}

/// Maps signed to unsigned so that small magnitudes are small numbers:
/// 0, -1, 1, -2, 2, … → 0, 1, 2, 3, 4, …
pub fn zigzag(v: i64) -> u64 {
    ((v << 1) ^ (v >> 63)) as u64
}

pub fn unzigzag(z: u64) -> i64 {
    ((z >> 1) as i64) ^ -((z & 1) as i64)
}

/// Bits needed to hold `v` (0 for 0).
pub fn bits_for(v: u64) -> u32 {
    64 - v.leading_zeros()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn what_is_written_is_read_back(fields in proptest::collection::vec((any::<u32>(), 0u32..=32), 0..200)) {
            let mut w = BitWriter::new();
            for &(value, bits) in &fields {
                w.write(value, bits);
            }
            let len = w.bit_len();
            prop_assert_eq!(len, fields.iter().map(|&(_, b)| b as usize).sum::<usize>());
            let bytes = w.finish();
            prop_assert_eq!(bytes.len(), len.div_ceil(8));
            let mut r = BitReader::new(&bytes);
            for &(value, bits) in &fields {
                let mask = if bits == 32 { u32::MAX } else { (1u32 << bits) - 1 };
                prop_assert_eq!(r.read(bits).expect("in range"), value & mask);
            }
            prop_assert!(r.finish().is_ok());
        }

        #[test]
        fn appended_bits_follow_on(
            a in (any::<u32>(), 0u32..=32),
            b in proptest::collection::vec((any::<u32>(), 0u32..=32), 0..6),
        ) {
            let mut first = BitWriter::new();
            first.write(a.0, a.1);
            let mut second = BitWriter::new();
            let mut whole = BitWriter::new();
            whole.write(a.0, a.1);
            for &(value, bits) in &b {
                second.write(value, bits);
                whole.write(value, bits);
            }
            first.append(&second);
            prop_assert_eq!(first.finish(), whole.finish());
        }

        #[test]
        fn copied_ranges_are_the_bits_written_there(
            fields in proptest::collection::vec((any::<u32>(), 0u32..=32), 1..40),
            pick in any::<proptest::sample::Index>(),
            more in 0usize..6,
            lead in 0u32..=32,
        ) {
            let mut source = BitWriter::new();
            let mut starts = Vec::new();
            for &(value, bits) in &fields {
                starts.push(source.bit_len());
                source.write(value, bits);
            }
            let mut store = BitStore::default();
            source.finish_into(&mut store);
            // Fields `i..=j` at once (more than 64 bits, often), after
            // `lead` bits, so that every alignment is copied.
            let i = pick.index(fields.len());
            let j = (i + more).min(fields.len() - 1);
            let len: u32 = fields[i..=j].iter().map(|f| f.1).sum();
            let mut copied = BitWriter::new();
            copied.write(u32::MAX, lead);
            copied.append_range(&store, starts[i], len as usize);
            let mut direct = BitWriter::new();
            direct.write(u32::MAX, lead);
            for &(value, bits) in &fields[i..=j] {
                direct.write(value, bits);
            }
            prop_assert_eq!(copied.finish(), direct.finish());
        }

        #[test]
        fn a_slice_writer_places_what_a_bit_writer_writes(
            fields in proptest::collection::vec((any::<u32>(), 0u32..=32), 1..40),
            ranges in proptest::collection::vec((any::<proptest::sample::Index>(), 0usize..200), 0..6),
        ) {
            let mut source = BitWriter::new();
            for &(value, bits) in &fields {
                source.write(value, bits);
            }
            let stored = source.bit_len();
            let mut store = BitStore::default();
            source.finish_into(&mut store);
            // The same fields, then ranges of the store (of any length and
            // alignment), through both writers.
            let mut direct = BitWriter::new();
            let mut bytes = vec![0; 40 * 4 + 6 * 26 + SLICE_PADDING];
            let mut placed = SliceWriter::new(&mut bytes);
            for &(value, bits) in &fields {
                direct.write(value, bits);
                placed.write(value, bits);
            }
            for (k, &(at, len)) in ranges.iter().enumerate() {
                let start = at.index(stored.max(1));
                let len = len.min(stored - start.min(stored));
                if k % 2 == 1 {
                    direct.write(1, 1);
                    if len > 0 {
                        direct.append_range(&store, start, len);
                    }
                    placed.append_range_after_one(&store, start, len);
                } else if len > 0 {
                    direct.append_range(&store, start, len);
                    placed.append_range(&store, start, len);
                }
            }
            let len = placed.bit_len();
            prop_assert_eq!(len, direct.bit_len());
            let direct = direct.finish();
            prop_assert_eq!(&bytes[..len.div_ceil(8)], &direct[..]);
            prop_assert!(bytes[len.div_ceil(8)..].iter().all(|&b| b == 0));
        }

        #[test]
        fn zigzag_round_trips(v in any::<i64>()) {
            prop_assert_eq!(unzigzag(zigzag(v)), v);
        }
    }

    #[test]
    fn reading_past_the_end_is_an_error() {
        let mut r = BitReader::new(&[0xff]);
        assert_eq!(r.read(5).expect("5 of 8 bits"), 0x1f);
        assert!(r.read(4).is_err());
        assert!(r.read(33).is_err());
        assert_eq!(r.read(3).expect("the last 3"), 0x7);
        assert!(r.read_bool().is_err());
    }

    #[test]
    fn trailing_bytes_are_refused() {
        let r = BitReader::new(&[0, 0]);
        assert!(r.finish().is_err());
    }

    #[test]
    fn small_magnitudes_zigzag_to_small_numbers() {
        assert_eq!(
            [0, -1, 1, -2, 2].map(zigzag),
            [0, 1, 2, 3, 4],
            "zigzag order"
        );
        assert_eq!(bits_for(0), 0);
        assert_eq!(bits_for(1), 1);
        assert_eq!(bits_for(255), 8);
        assert_eq!(bits_for(256), 9);
    }
}
