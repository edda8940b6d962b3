//! Per-tick traffic in unreliable datagrams: client inputs, server snapshots.
//!
//! A snapshot of a large world is split into parts, each one datagram and each
//! decodable alone given the snapshot's baseline (a lost part loses only its
//! bodies, for one snapshot, and keeps that snapshot from being a baseline).
//! Rigid bodies travel as quantised poses, other movable particles as quantised
//! positions; both with velocities, for extrapolation and prediction. The
//! state is bit-packed by [`snapshot::codec`]; bincode frames the datagram.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::codec::{self, ProtocolError};
use crate::snapshot;
pub use crate::snapshot::{BodyState, ParticleState, SnapshotBody};

/// Inputs repeated in every input datagram, newest first, so a lost datagram
/// costs nothing while the next one arrives.
pub const INPUT_HISTORY: usize = 8;

/// One tick of a player's intent.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Input {
    /// Increases by one per input; 0 is never used.
    pub sequence: u32,
    /// The server tick this input is meant for.
    pub tick: u64,
    /// Desired direction of motion, length at most 1 (longer is clamped).
    pub movement: [f32; 3],
    pub jump: bool,
    pub grab: bool,
}

impl Input {
    /// The movement with NaN and infinity zeroed and the length clamped to 1.
    pub fn sanitized_movement(&self) -> DVec3 {
        let m = DVec3::new(
            f64::from(self.movement[0]),
            f64::from(self.movement[1]),
            f64::from(self.movement[2]),
        );
        if !m.is_finite() {
            return DVec3::ZERO;
        }
        let length = m.length();
        if length > 1.0 { m / length } else { m }
    }
}

/// Client → server datagram.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ClientDatagram {
    Input {
        /// Newest first, at most [`INPUT_HISTORY`].
        inputs: Vec<Input>,
        /// The newest snapshot tick this client has received (0: none).
        ack_snapshot_tick: u64,
    },
}

/// The fixed part of every snapshot datagram.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SnapshotHeader {
    pub tick: u64,
    /// Simulated server time at that tick (s).
    pub time: f64,
    /// The snapshot tick this one is a delta against (0: none, a full
    /// snapshot). The client decodes it only if it holds exactly that
    /// snapshot, complete.
    pub baseline: u64,
    /// The newest input sequence of this client the server has applied (0:
    /// none). The server sends it in part 0 and 0 in the other parts, so that
    /// parts 1.. are the same bytes for every client sharing the baseline.
    pub ack_input: u32,
    pub part: u16,
    pub parts: u16,
}

/// Server → client datagram.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ServerDatagram {
    Snapshot {
        header: SnapshotHeader,
        /// One part of the bit-packed state ([`snapshot::codec`]), decoded
        /// against the header's baseline. (The same bytes on the wire as a
        /// sequence of `u8`, read and written at once.)
        #[serde(with = "serde_bytes")]
        payload: Vec<u8>,
    },
}

/// What a snapshot datagram's header says besides its part: the snapshot's
/// tick and time, its baseline's tick (0: none) and the client's newest
/// applied input.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stamp {
    pub tick: u64,
    pub time: f64,
    pub baseline: u64,
    pub ack_input: u32,
}

/// `parts` as a datagram's part count (at most `u16::MAX`).
fn part_count(parts: usize) -> Result<u16, ProtocolError> {
    u16::try_from(parts).map_err(|_| ProtocolError::TooLarge {
        size: parts,
        limit: usize::from(u16::MAX),
    })
}

/// Bytes reserved for the tag and header in every snapshot datagram.
pub const SNAPSHOT_HEADER_BUDGET: usize = 40;

pub fn encode_client(datagram: &ClientDatagram) -> Result<Vec<u8>, ProtocolError> {
    codec::encode(datagram, "client datagram")
}

/// Largest client datagram accepted (bytes): [`INPUT_HISTORY`] inputs take
/// at most about 250.
pub const MAX_CLIENT_DATAGRAM: usize = 1024;

pub fn decode_client(bytes: &[u8]) -> Result<ClientDatagram, ProtocolError> {
    let datagram: ClientDatagram = codec::decode(bytes, MAX_CLIENT_DATAGRAM, "client datagram")?;
    let ClientDatagram::Input { inputs, .. } = &datagram;
    if inputs.len() > INPUT_HISTORY {
        return Err(ProtocolError::Invalid {
            what: "input datagram",
            reason: format!("{} inputs, at most {INPUT_HISTORY}", inputs.len()),
        });
    }
    Ok(datagram)
}

pub fn decode_server(bytes: &[u8]) -> Result<ServerDatagram, ProtocolError> {
    codec::decode(bytes, crate::MAX_DATAGRAM, "server datagram")
}

/// A snapshot encoded once for every client that shares its baseline, split
/// into parts; [`EncodedSnapshot::datagram`] adds a client's ack.
///
/// bincode encodes an enum as its variant index then the fields in order, so a
/// snapshot datagram is `[tag, tick, time, baseline]` (the same for everyone
/// sharing the baseline), then the client's `ack_input`, then `[part, parts,
/// payload]` (the same again): both shared pieces are encoded once, and a
/// client's datagram costs one allocation and two copies.
#[derive(Clone, Debug, PartialEq)]
pub struct EncodedSnapshot {
    pub tick: u64,
    pub time: f64,
    pub baseline: u64,
    /// The encoded variant tag, tick, time and baseline.
    prefix: Vec<u8>,
    /// Each part's encoded `part`, `parts` and payload.
    pub parts: Vec<Vec<u8>>,
}

impl EncodedSnapshot {
    /// Encodes `state` at `tick` against `baseline` (its tick and state; `None`:
    /// a full snapshot) in parts whose datagrams fit in `max_datagram` bytes.
    pub fn encode(
        tick: u64,
        time: f64,
        state: &SnapshotBody,
        baseline: Option<(u64, &SnapshotBody)>,
        max_datagram: usize,
    ) -> Result<Self, ProtocolError> {
        let budget = Self::part_budget(max_datagram);
        let baseline = baseline.filter(|(t, _)| *t != 0);
        let payloads = snapshot::codec::encode(state, baseline.map(|(_, b)| b), budget)?;
        Self::from_payloads(tick, time, baseline.map_or(0, |(t, _)| t), &payloads)
    }

    /// Bytes of bit-packed state one part may carry in a datagram of
    /// `max_datagram` bytes (the payload's length prefix takes at most 3
    /// bytes below 64 KiB).
    pub fn part_budget(max_datagram: usize) -> usize {
        max_datagram.saturating_sub(SNAPSHOT_HEADER_BUDGET + 3)
    }

    /// The datagrams of a snapshot planned for one client
    /// ([`snapshot::plan`]), against the snapshot of `stamp.baseline` (0:
    /// none, and the plan has no baseline), in parts that fit in
    /// `max_datagram` bytes: each is written into `buffer` (its memory
    /// reused from client to client) and handed to `each`, so a part's bits
    /// go straight after its header with no payload or part of their own.
    /// Returns the bound [`EncodedSnapshot::total_len`] gives for the same
    /// parts (what a sender charges to the client's budget).
    pub fn write_planned(
        stamp: Stamp,
        plan: &snapshot::plan::Plan<'_>,
        max_datagram: usize,
        buffer: &mut Vec<u8>,
        mut each: impl FnMut(&[u8]),
    ) -> Result<usize, ProtocolError> {
        let packing = snapshot::plan::pack(plan, Self::part_budget(max_datagram))?;
        let count = part_count(packing.parts())?;
        let mut total = 0;
        for part in 0..packing.parts() {
            buffer.clear();
            codec::encode_into(&0u32, buffer, "datagram tag")?;
            codec::encode_into(
                &(stamp.tick, stamp.time, stamp.baseline),
                buffer,
                "snapshot header",
            )?;
            let prefix = buffer.len();
            codec::encode_into(&stamp.ack_input, buffer, "snapshot ack")?;
            let shared = buffer.len();
            codec::encode_into(&(part as u16, count), buffer, "snapshot part index")?;
            // The payload as serde_bytes has it: its length, then its bytes.
            let len = packing.part_len(part);
            codec::encode_into(&(len as u64), buffer, "snapshot payload")?;
            packing.write_part(part, buffer);
            total += prefix + 5 + (buffer.len() - shared);
            each(buffer);
        }
        Ok(total)
    }

    fn from_payloads(
        tick: u64,
        time: f64,
        baseline_tick: u64,
        payloads: &[Vec<u8>],
    ) -> Result<Self, ProtocolError> {
        let count = part_count(payloads.len())?;
        let mut parts = Vec::with_capacity(payloads.len());
        for (index, payload) in payloads.iter().enumerate() {
            let mut part = Vec::with_capacity(payload.len() + 8);
            codec::encode_into(&(index as u16, count), &mut part, "snapshot part index")?;
            codec::encode_into(
                &serde_bytes::Bytes::new(payload),
                &mut part,
                "snapshot payload",
            )?;
            parts.push(part);
        }
        let mut prefix = codec::encode(&0u32, "datagram tag")?;
        codec::encode_into(&(tick, time, baseline_tick), &mut prefix, "snapshot header")?;
        Ok(Self {
            tick,
            time,
            baseline: baseline_tick,
            prefix,
            parts,
        })
    }

    /// The datagram of part `part` for a client whose newest applied input is `ack_input`.
    pub fn datagram(&self, part: usize, ack_input: u32) -> Result<Vec<u8>, ProtocolError> {
        let mut out = Vec::with_capacity(self.max_datagram_len());
        self.append_datagram(part, ack_input, &mut out)?;
        Ok(out)
    }

    /// Appends the datagram of part `part` to `out` (a client's datagrams can
    /// then share one allocation).
    pub fn append_datagram(
        &self,
        part: usize,
        ack_input: u32,
        out: &mut Vec<u8>,
    ) -> Result<(), ProtocolError> {
        let shared = self.parts.get(part).ok_or_else(|| ProtocolError::Invalid {
            what: "snapshot part",
            reason: format!("part {part} of {}", self.parts.len()),
        })?;
        let mut ack = [0u8; 8];
        let ack_len = codec::encode_into_slice(&ack_input, &mut ack, "snapshot ack")?;
        out.extend_from_slice(&self.prefix);
        out.extend_from_slice(&ack[..ack_len]);
        out.extend_from_slice(shared);
        Ok(())
    }

    /// An upper bound of one part's datagram length.
    pub fn max_datagram_len(&self) -> usize {
        self.prefix.len() + 5 + self.parts.iter().map(Vec::len).max().unwrap_or(0)
    }

    /// An upper bound of all parts' datagrams together.
    pub fn total_len(&self) -> usize {
        self.parts
            .iter()
            .map(|p| self.prefix.len() + 5 + p.len())
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(bodies: usize, particles: usize) -> SnapshotBody {
        SnapshotBody {
            bodies: (0..bodies as u32)
                .map(|i| BodyState {
                    id: i,
                    position: [i as i32 * 1000, -5000, 123_456],
                    orientation: snapshot::quantize::orientation(glam::DQuat::from_rotation_y(
                        i as f64 * 0.01,
                    )),
                    velocity: [1, 2, -3],
                })
                .collect(),
            particles: (0..particles as u32)
                .map(|i| ParticleState {
                    index: 10_000 + i,
                    position: [i as i32, 2, 3],
                    velocity: [0, -900, 0],
                })
                .collect(),
        }
    }

    #[test]
    fn parts_fit_the_datagram_and_reassemble_the_state() {
        let body = sample(901, 300);
        let snapshot = EncodedSnapshot::encode(42, 0.7, &body, None, 1160).expect("encode");
        assert!(snapshot.parts.len() > 5, "{} parts", snapshot.parts.len());
        let mut decoded = SnapshotBody::default();
        for part in 0..snapshot.parts.len() {
            let bytes = snapshot.datagram(part, 7).expect("encode");
            assert!(bytes.len() <= 1160, "part {part} is {} bytes", bytes.len());
            let ServerDatagram::Snapshot { header, payload } =
                decode_server(&bytes).expect("decode");
            assert_eq!(
                (
                    header.tick,
                    header.baseline,
                    header.ack_input,
                    header.part as usize
                ),
                (42, 0, 7, part)
            );
            assert_eq!(header.parts as usize, snapshot.parts.len());
            snapshot::codec::decode_part(&payload, None, &mut decoded).expect("a full part");
        }
        assert_eq!(decoded, body);
    }

    /// A full snapshot planned by hand: each entity's state written once
    /// into a store, as a sender that plans its own entities does.
    fn planned_datagrams(body: &SnapshotBody, max_datagram: usize) -> (Vec<Vec<u8>>, usize) {
        use snapshot::bits::{BitStore, BitWriter};
        use snapshot::plan::{Plan, Planned};
        let bounds = snapshot::codec::bounds_of(body);
        let mut w = BitWriter::new();
        let mut plan_of = |key: u32, write: &dyn Fn(&mut BitWriter)| {
            let start = w.bit_len();
            write(&mut w);
            Planned {
                key,
                in_baseline: false,
                changed: true,
                start: start as u32,
                bits: (w.bit_len() - start) as u32,
            }
        };
        let bodies: Vec<Planned> = body
            .bodies
            .iter()
            .map(|b| {
                plan_of(b.id, &|w| {
                    snapshot::codec::write_entity(b, None, &bounds, w)
                })
            })
            .collect();
        let particles: Vec<Planned> = body
            .particles
            .iter()
            .map(|p| {
                plan_of(p.index, &|w| {
                    snapshot::codec::write_entity(p, None, &bounds, w)
                })
            })
            .collect();
        let mut store = BitStore::default();
        w.finish_into(&mut store);
        let plan = Plan {
            bodies: &bodies,
            particles: &particles,
            has_baseline: false,
            same_keys: [false; 2],
            bounds,
            store: &store,
        };
        let stamp = Stamp {
            tick: 42,
            time: 0.7,
            baseline: 0,
            ack_input: 7,
        };
        let mut datagrams = Vec::new();
        let mut buffer = Vec::new();
        let total = EncodedSnapshot::write_planned(stamp, &plan, max_datagram, &mut buffer, |d| {
            datagrams.push(d.to_vec())
        })
        .expect("it fits");
        (datagrams, total)
    }

    #[test]
    fn planned_datagrams_are_the_encoded_snapshots_bytes() {
        for (bodies, particles) in [(0, 0), (3, 2), (901, 300)] {
            let body = sample(bodies, particles);
            let encoded = EncodedSnapshot::encode(42, 0.7, &body, None, 1160).expect("encode");
            let expected: Vec<Vec<u8>> = (0..encoded.parts.len())
                .map(|part| encoded.datagram(part, 7).expect("a part"))
                .collect();
            let (planned, total) = planned_datagrams(&body, 1160);
            assert_eq!(planned, expected, "{bodies} bodies, {particles} particles");
            assert_eq!(total, encoded.total_len());
        }
    }

    #[test]
    fn garbage_is_an_error_not_a_panic() {
        for bytes in [
            &[][..],
            &[0xff; 3][..],
            &[0, 0xff, 0xff, 0xff, 0xff, 0xff, 0x0f][..],
        ] {
            assert!(decode_server(bytes).is_err());
            assert!(decode_client(bytes).is_err());
        }
    }

    #[test]
    fn oversized_input_history_is_refused() {
        let input = Input {
            sequence: 1,
            tick: 1,
            movement: [0.0; 3],
            jump: false,
            grab: false,
        };
        let bytes = encode_client(&ClientDatagram::Input {
            inputs: vec![input; INPUT_HISTORY + 1],
            ack_snapshot_tick: 0,
        })
        .expect("encode");
        assert!(matches!(
            decode_client(&bytes),
            Err(ProtocolError::Invalid { .. })
        ));
    }

    /// Found by the `datagram` fuzz target: an input with a NaN movement
    /// decodes (the server drops it on arrival) and re-encodes byte for byte,
    /// though it is not equal to itself.
    #[test]
    fn a_nan_movement_decodes_sanitises_and_re_encodes_the_same() {
        let bytes = [
            0x00, 0x01, 0x3a, 0x2d, 0xfc, 0xff, 0x00, 0x00, 0xfd, 0xfd, 0xfd, 0xbf, 0x00, 0x00,
            0xfd, 0xff, 0x00, 0x00, 0x00,
        ];
        let message = decode_client(&bytes).expect("decodes");
        let ClientDatagram::Input { inputs, .. } = &message;
        assert!(inputs[0].movement[2].is_nan());
        assert_eq!(inputs[0].sanitized_movement(), DVec3::ZERO);
        assert_eq!(encode_client(&message).expect("encodes"), bytes);
    }

    #[test]
    fn movement_is_sanitised() {
        let mut input = Input {
            sequence: 1,
            tick: 1,
            movement: [f32::NAN, 0.0, 0.0],
            jump: false,
            grab: false,
        };
        assert_eq!(input.sanitized_movement(), DVec3::ZERO);
        input.movement = [30.0, 40.0, 0.0];
        assert!((input.sanitized_movement().length() - 1.0).abs() < 1e-12);
    }
}
