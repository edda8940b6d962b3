//! The bit-packed snapshot codec on random states: full and delta snapshots
//! decode to the encoded state bit for bit, parts fit their budget, the
//! smaller changed-entity encoding is chosen, and garbage is an error.

use glam::{DQuat, DVec3};
use proptest::prelude::*;
use quiver_protocol::datagram::{BodyState, ParticleState, SnapshotBody};
use quiver_protocol::snapshot::codec::{decode_part, encode};
use quiver_protocol::snapshot::quantize;

const PART_BYTES: usize = 1100;

fn body(id: u32, p: [i32; 3], q: [f64; 4], v: [i32; 3]) -> BodyState {
    BodyState {
        id,
        position: p,
        orientation: quantize::orientation(DQuat::from_xyzw(q[0], q[1], q[2], q[3])),
        velocity: v,
    }
}

fn coordinate() -> impl Strategy<Value = i32> {
    prop_oneof![-2000i32..2000, any::<i32>()]
}

fn bodies() -> impl Strategy<Value = Vec<BodyState>> {
    proptest::collection::vec(
        (
            1u32..5,
            [coordinate(), coordinate(), coordinate()],
            [-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0],
            [coordinate(), coordinate(), coordinate()],
        ),
        0..400,
    )
    .prop_map(|items| {
        let mut id = 0u32;
        items
            .into_iter()
            .map(|(gap, p, q, v)| {
                id += gap;
                body(id, p, q, v)
            })
            .collect()
    })
}

fn particles() -> impl Strategy<Value = Vec<ParticleState>> {
    proptest::collection::vec(
        (
            1u32..3,
            [coordinate(), coordinate(), coordinate()],
            [coordinate(), coordinate(), coordinate()],
        ),
        0..300,
    )
    .prop_map(|items| {
        let mut index = 1000u32;
        items
            .into_iter()
            .map(|(gap, position, velocity)| {
                index += gap;
                ParticleState {
                    index,
                    position,
                    velocity,
                }
            })
            .collect()
    })
}

/// A next state: each entity kept, nudged, moved far, or dropped; a few added.
fn evolve(base: &SnapshotBody, choices: &[u8]) -> SnapshotBody {
    let pick = |i: usize| choices.get(i % choices.len().max(1)).copied().unwrap_or(0);
    let mut bodies = Vec::new();
    for (i, b) in base.bodies.iter().enumerate() {
        let mut b = *b;
        match pick(i) % 5 {
            0 | 1 => {}
            2 => {
                b.position[0] = b.position[0].wrapping_add(3);
                b.velocity[1] = b.velocity[1].wrapping_sub(40);
                let q = quantize::orientation_from(b.orientation) * DQuat::from_rotation_x(0.01);
                b.orientation = quantize::orientation(q);
            }
            3 => {
                b.position = [i32::MIN, 0, i32::MAX];
                b.orientation = quantize::orientation(DQuat::from_rotation_z(2.5));
            }
            _ => continue,
        }
        bodies.push(b);
    }
    let next_id = base.bodies.last().map_or(1, |b| b.id + 7);
    bodies.push(body(next_id, [1, 2, 3], [0.1, 0.2, 0.3, 0.9], [0, 0, 0]));
    let mut particles = Vec::new();
    for (i, p) in base.particles.iter().enumerate() {
        let mut p = *p;
        match pick(i + 1) % 4 {
            0 | 1 => {}
            2 => p.position[2] = p.position[2].wrapping_add(700),
            _ => continue,
        }
        particles.push(p);
    }
    SnapshotBody { bodies, particles }
}

fn round_trip(state: &SnapshotBody, baseline: Option<&SnapshotBody>) -> (SnapshotBody, usize) {
    let parts = encode(state, baseline, PART_BYTES).expect("encodes");
    let mut decoded = SnapshotBody::default();
    let mut bytes = 0;
    for part in &parts {
        assert!(part.len() <= PART_BYTES, "a part of {} bytes", part.len());
        bytes += part.len();
        decode_part(part, baseline, &mut decoded).expect("decodes");
    }
    (decoded, bytes)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn full_and_delta_snapshots_decode_bit_for_bit(
        bodies in bodies(),
        particles in particles(),
        choices in proptest::collection::vec(any::<u8>(), 1..64),
    ) {
        let baseline = SnapshotBody { bodies, particles };
        let (full, _) = round_trip(&baseline, None);
        prop_assert_eq!(&full, &baseline);
        let next = evolve(&baseline, &choices);
        let (delta, _) = round_trip(&next, Some(&baseline));
        prop_assert_eq!(&delta, &next);
        let (same, _) = round_trip(&baseline, Some(&baseline));
        prop_assert_eq!(&same, &baseline);
    }

    #[test]
    fn garbage_is_an_error_or_a_state_never_a_panic(
        bytes in proptest::collection::vec(any::<u8>(), 0..600),
        bodies in bodies(),
    ) {
        let baseline = SnapshotBody { bodies, particles: Vec::new() };
        let mut out = SnapshotBody::default();
        let _ = decode_part(&bytes, None, &mut out);
        let _ = decode_part(&bytes, Some(&baseline), &mut out);
    }
}

/// 901 resting cubes in a grid, one of them a big one.
fn resting_grid() -> SnapshotBody {
    let bodies = (0..901u32)
        .map(|i| BodyState {
            id: i,
            position: quantize::position(DVec3::new(f64::from(i % 30), 0.25, f64::from(i / 30))),
            orientation: quantize::orientation(DQuat::from_rotation_y(f64::from(i) * 0.1)),
            velocity: [0; 3],
        })
        .collect();
    SnapshotBody {
        bodies,
        particles: Vec::new(),
    }
}

#[test]
fn an_unchanged_world_costs_a_bit_per_body_or_less() {
    let world = resting_grid();
    let (decoded, full_bytes) = round_trip(&world, None);
    assert_eq!(decoded, world);
    let (decoded, delta_bytes) = round_trip(&world, Some(&world));
    assert_eq!(decoded, world);
    // Relative indices of no changed body: the part header only.
    assert!(delta_bytes < 40, "{delta_bytes} bytes for nothing changed");
    // In full: x and z in 15 bits each (30 m), y in none (all at one height),
    // 35 bits of orientation, a zero-velocity bit and a one-bit key gap, and per part a header of about 200 bits.
    assert!(full_bytes * 8 <= 901 * 69, "{full_bytes} bytes in full");
}

#[test]
fn few_changes_use_relative_indices_and_many_use_changed_bits() {
    let world = resting_grid();
    let mut few = world.clone();
    for b in few.bodies.iter_mut().step_by(100) {
        b.position[1] += 1;
    }
    let (decoded, few_bytes) = round_trip(&few, Some(&world));
    assert_eq!(decoded, few);
    // 10 changed: a gap code and a one-axis delta each, well under a bit per body.
    assert!(few_bytes < 901 / 8, "{few_bytes} bytes for 10 changes");
    let mut half = world.clone();
    for b in half.bodies.iter_mut().step_by(2) {
        b.position[1] += 1;
    }
    let (decoded, half_bytes) = round_trip(&half, Some(&world));
    assert_eq!(decoded, half);
    // Changed bits: 1 bit per body, and per changed one 3 field flags and
    // 1 + 6 + 1 bits of position delta.
    assert!(
        half_bytes <= (901 + 451 * 11) / 8 + 60,
        "{half_bytes} bytes"
    );
}

#[test]
fn unsorted_or_off_lattice_states_are_refused() {
    let mut world = resting_grid();
    world.bodies.swap(0, 1);
    assert!(encode(&world, None, PART_BYTES).is_err());
    let mut world = resting_grid();
    world.bodies[3].orientation = [1, 2, 3, 32000];
    assert!(encode(&world, None, PART_BYTES).is_err());
}

#[test]
fn a_delta_needs_its_baseline_and_a_full_part_refuses_one() {
    let world = resting_grid();
    let mut next = world.clone();
    next.bodies[5].velocity = [1, 2, 3];
    let delta = encode(&next, Some(&world), PART_BYTES).expect("encodes");
    let mut out = SnapshotBody::default();
    assert!(decode_part(&delta[0], None, &mut out).is_err());
    let full = encode(&next, None, PART_BYTES).expect("encodes");
    assert!(decode_part(&full[0], Some(&world), &mut out).is_err());
}

#[test]
fn an_empty_world_is_one_small_part() {
    let empty = SnapshotBody::default();
    let (decoded, bytes) = round_trip(&empty, None);
    assert_eq!(decoded, empty);
    assert!(bytes < 20);
    let (decoded, _) = round_trip(&empty, Some(&empty));
    assert_eq!(decoded, empty);
}
