//! One frame of the world for the page, in binary: what moved at one tick,
//! as the snapshot capture quantised it. Little-endian, fixed-size records,
//! so the page reads it with a `DataView` and no parsing:
//!
//! ```text
//! header   (32 bytes)  magic "QVF1" | sequence u32 | tick u64 | time f64
//!                      | body count u32 | particle count u32
//! bodies   (24 bytes)  id u32 | position i32 x3 | orientation i16 x4 (x, y, z, w)
//! particles (16 bytes) index u32 | position i32 x3
//! ```
//!
//! Positions are in units of [`POSITION_STEP`](quiver_protocol::snapshot::quantize::POSITION_STEP)
//! metres, orientations in 1/32767ths: the snapshot's own numbers, so the
//! page sees exactly what players are sent (velocities stay out: the page
//! draws, it does not predict). A rigid body comes as its pose; the page
//! places its particles from the rest offsets in the [`ViewScene`](crate::scene::ViewScene).

use quiver_protocol::datagram::{BodyState, ParticleState, SnapshotBody};

pub const MAGIC: [u8; 4] = *b"QVF1";
pub const HEADER_LEN: usize = 32;
pub const BODY_LEN: usize = 24;
pub const PARTICLE_LEN: usize = 16;

/// A decoded frame (tests, replays and the fuzzer; the page has its own reader).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frame {
    /// Frames published before this one: gaps show frames a reader missed.
    pub sequence: u32,
    pub tick: u64,
    pub time: f64,
    pub bodies: Vec<BodyState>,
    /// Index and quantised position.
    pub particles: Vec<(u32, [i32; 3])>,
}

#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    #[error("a frame is at least {HEADER_LEN} bytes, got {0}")]
    Short(usize),
    #[error("not a frame: the magic is {0:?}, expected \"QVF1\"")]
    Magic([u8; 4]),
    #[error("a frame of {bodies} bodies and {particles} particles is {expected} bytes, got {got}")]
    Length {
        bodies: u32,
        particles: u32,
        expected: usize,
        got: usize,
    },
}

/// The encoded length of a frame of `state`.
pub fn encoded_len(state: &SnapshotBody) -> usize {
    HEADER_LEN + state.bodies.len() * BODY_LEN + state.particles.len() * PARTICLE_LEN
}

/// Encodes `state` captured at `tick` (world time `time`) as frame number `sequence`.
pub fn encode(sequence: u32, tick: u64, time: f64, state: &SnapshotBody) -> Vec<u8> {
    let mut out = Vec::with_capacity(encoded_len(state));
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&sequence.to_le_bytes());
    out.extend_from_slice(&tick.to_le_bytes());
    out.extend_from_slice(&time.to_le_bytes());
    out.extend_from_slice(&(state.bodies.len() as u32).to_le_bytes());
    out.extend_from_slice(&(state.particles.len() as u32).to_le_bytes());
    for b in &state.bodies {
        out.extend_from_slice(&b.id.to_le_bytes());
        for v in b.position {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for v in b.orientation {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    for p in &state.particles {
        push_particle(&mut out, p);
    }
    out
}

fn push_particle(out: &mut Vec<u8>, p: &ParticleState) {
    out.extend_from_slice(&p.index.to_le_bytes());
    for v in p.position {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

fn u32_at(bytes: &[u8], at: usize) -> u32 {
    let mut b = [0u8; 4];
    b.copy_from_slice(&bytes[at..at + 4]);
    u32::from_le_bytes(b)
}

fn i32_at(bytes: &[u8], at: usize) -> i32 {
    u32_at(bytes, at) as i32
}

fn u64_at(bytes: &[u8], at: usize) -> u64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&bytes[at..at + 8]);
    u64::from_le_bytes(b)
}

fn i16_at(bytes: &[u8], at: usize) -> i16 {
    i16::from_le_bytes([bytes[at], bytes[at + 1]])
}

/// Decodes a frame, checking its length against its counts first.
pub fn decode(bytes: &[u8]) -> Result<Frame, FrameError> {
    if bytes.len() < HEADER_LEN {
        return Err(FrameError::Short(bytes.len()));
    }
    let magic = [bytes[0], bytes[1], bytes[2], bytes[3]];
    if magic != MAGIC {
        return Err(FrameError::Magic(magic));
    }
    let bodies = u32_at(bytes, 24);
    let particles = u32_at(bytes, 28);
    let expected = (bodies as usize)
        .checked_mul(BODY_LEN)
        .zip((particles as usize).checked_mul(PARTICLE_LEN))
        .and_then(|(b, p)| b.checked_add(p))
        .and_then(|n| n.checked_add(HEADER_LEN));
    if expected != Some(bytes.len()) {
        return Err(FrameError::Length {
            bodies,
            particles,
            expected: expected.unwrap_or(usize::MAX),
            got: bytes.len(),
        });
    }
    let mut frame = Frame {
        sequence: u32_at(bytes, 4),
        tick: u64_at(bytes, 8),
        time: f64::from_bits(u64_at(bytes, 16)),
        bodies: Vec::with_capacity(bodies as usize),
        particles: Vec::with_capacity(particles as usize),
    };
    let mut at = HEADER_LEN;
    for _ in 0..bodies {
        let position = [
            i32_at(bytes, at + 4),
            i32_at(bytes, at + 8),
            i32_at(bytes, at + 12),
        ];
        let orientation = [
            i16_at(bytes, at + 16),
            i16_at(bytes, at + 18),
            i16_at(bytes, at + 20),
            i16_at(bytes, at + 22),
        ];
        frame.bodies.push(BodyState {
            id: u32_at(bytes, at),
            position,
            orientation,
            velocity: [0; 3],
        });
        at += BODY_LEN;
    }
    for _ in 0..particles {
        let position = [
            i32_at(bytes, at + 4),
            i32_at(bytes, at + 8),
            i32_at(bytes, at + 12),
        ];
        frame.particles.push((u32_at(bytes, at), position));
        at += PARTICLE_LEN;
    }
    Ok(frame)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn state(bodies: &[(u32, [i32; 3], [i16; 4])], particles: &[(u32, [i32; 3])]) -> SnapshotBody {
        SnapshotBody {
            bodies: bodies
                .iter()
                .map(|&(id, position, orientation)| BodyState {
                    id,
                    position,
                    orientation,
                    velocity: [7, 8, 9],
                })
                .collect(),
            particles: particles
                .iter()
                .map(|&(index, position)| ParticleState {
                    index,
                    position,
                    velocity: [1, 2, 3],
                })
                .collect(),
        }
    }

    proptest! {
        #[test]
        fn a_frame_decodes_to_what_was_encoded_without_velocities(
            sequence: u32,
            tick: u64,
            time in -1e9f64..1e9,
            bodies in prop::collection::vec((any::<u32>(), any::<[i32; 3]>(), any::<[i16; 4]>()), 0..20),
            particles in prop::collection::vec((any::<u32>(), any::<[i32; 3]>()), 0..20),
        ) {
            let s = state(&bodies, &particles);
            let bytes = encode(sequence, tick, time, &s);
            prop_assert_eq!(bytes.len(), encoded_len(&s));
            let frame = decode(&bytes).expect("decodes");
            prop_assert_eq!(frame.sequence, sequence);
            prop_assert_eq!(frame.tick, tick);
            prop_assert_eq!(frame.time.to_bits(), time.to_bits());
            prop_assert_eq!(frame.particles, particles);
            for (b, (id, position, orientation)) in frame.bodies.iter().zip(&bodies) {
                prop_assert_eq!((b.id, b.position, b.orientation, b.velocity), (*id, *position, *orientation, [0; 3]));
            }
        }

        #[test]
        fn any_bytes_decode_or_fail_without_panicking(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
            let _ = decode(&bytes);
        }
    }

    #[test]
    fn a_truncated_or_padded_frame_names_its_expected_length() {
        let bytes = encode(
            1,
            2,
            3.0,
            &state(&[(1, [1, 2, 3], [0, 0, 0, 32767])], &[(4, [5, 6, 7])]),
        );
        assert_eq!(bytes.len(), HEADER_LEN + BODY_LEN + PARTICLE_LEN);
        let short = &bytes[..bytes.len() - 1];
        assert_eq!(
            decode(short),
            Err(FrameError::Length {
                bodies: 1,
                particles: 1,
                expected: bytes.len(),
                got: bytes.len() - 1
            })
        );
        assert_eq!(decode(&bytes[..10]), Err(FrameError::Short(10)));
        let mut wrong = bytes.clone();
        wrong[0] = b'X';
        assert_eq!(decode(&wrong), Err(FrameError::Magic(*b"XVF1")));
    }
}
