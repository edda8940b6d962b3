//! Every wire message, control and datagram, survives encode → decode with the
//! same value, and re-encodes to the same bytes. A truncated encoding never
//! decodes (it is an error, not a panic).

use proptest::collection::vec;
use proptest::prelude::*;
use quiver_physics::bodies::BodyKind;
use quiver_protocol::avatar::AvatarSpec;
use quiver_protocol::control::{
    self, AdminCommand, ClientControl, MAX_NAME, ServerControl, Welcome,
};
use quiver_protocol::datagram::{
    self, ClientDatagram, INPUT_HISTORY, Input, ServerDatagram, SnapshotHeader,
};
use quiver_protocol::describe::{BodyDescription, SceneDescription};
use quiver_protocol::framing::FrameDecoder;
use quiver_protocol::{MAX_CONTROL_FRAME, codec};

fn finite() -> impl Strategy<Value = f64> {
    -1e12..1e12f64
}

fn finite32() -> impl Strategy<Value = f32> {
    -1e6..1e6f32
}

/// Names a `Hello` may carry: short, no control characters.
fn name() -> impl Strategy<Value = String> {
    proptest::string::string_regex(&format!("[a-zA-Z0-9 éü_-]{{0,{}}}", MAX_NAME / 2))
        .expect("valid regex")
}

fn client_control() -> impl Strategy<Value = ClientControl> {
    prop_oneof![
        (
            any::<u32>(),
            name(),
            proptest::option::of("[0-9a-f]{0,200}")
        )
            .prop_map(|(version, name, token)| ClientControl::Hello {
                version,
                name,
                token
            }),
        any::<u32>().prop_map(|hz| ClientControl::Admin(AdminCommand::SetTickRate { hz })),
        (any::<u32>(), ".{0,40}").prop_map(|(client, reason)| ClientControl::Admin(
            AdminCommand::Kick { client, reason }
        )),
        Just(ClientControl::Admin(AdminCommand::Players)),
        Just(ClientControl::Admin(AdminCommand::Status)),
        Just(ClientControl::Bye),
        any::<u64>().prop_map(|nonce| ClientControl::Ping { nonce }),
    ]
}

fn body_kind() -> impl Strategy<Value = BodyKind> {
    prop_oneof![
        Just(BodyKind::Rope),
        Just(BodyKind::Chain),
        Just(BodyKind::Cloth),
        Just(BodyKind::Box),
        Just(BodyKind::Tetrahedron),
        Just(BodyKind::Convex),
        Just(BodyKind::Ragdoll),
        Just(BodyKind::Balloon),
        Just(BodyKind::Soft),
        Just(BodyKind::Pile),
        Just(BodyKind::Sphere),
    ]
}

fn scene_description() -> impl Strategy<Value = SceneDescription> {
    let body = (
        any::<u32>(),
        body_kind(),
        vec(any::<u32>(), 0..8),
        proptest::option::of(vec([finite32(), finite32(), finite32()], 0..8)),
    )
        .prop_map(|(id, kind, particles, rest)| BodyDescription {
            id,
            kind,
            particles,
            rest,
        });
    (
        any::<u32>(),
        vec(finite32(), 0..16),
        vec((any::<u32>(), [finite32(), finite32(), finite32()]), 0..8),
        vec((any::<u32>(), any::<u32>()), 0..8),
        vec(body, 0..4),
    )
        .prop_map(
            |(particle_count, radius, fixed, links, bodies)| SceneDescription {
                particle_count,
                radius,
                fixed,
                links,
                bodies,
            },
        )
}

fn welcome() -> impl Strategy<Value = Welcome> {
    let spec = proptest::array::uniform7(finite()).prop_map(|v| AvatarSpec {
        radius: v[0],
        mass: v[1],
        move_force: v[2],
        max_speed: v[3],
        jump_speed: v[4],
        grab_reach: v[5],
        grab_stiffness: v[6],
    });
    (
        (any::<u32>(), any::<u32>(), any::<u32>(), spec),
        (any::<u32>(), finite(), any::<u32>(), any::<u64>()),
        ".{0,200}",
        scene_description(),
    )
        .prop_map(
            |(
                (version, client_id, avatar, avatar_spec),
                (tick_hz, dt, snapshot_hz, tick),
                scene_source,
                scene,
            )| Welcome {
                version,
                client_id,
                avatar,
                avatar_spec,
                tick_hz,
                dt,
                snapshot_hz,
                tick,
                scene_source,
                scene,
            },
        )
}

fn server_control() -> impl Strategy<Value = ServerControl> {
    prop_oneof![
        welcome().prop_map(ServerControl::Welcome),
        (any::<u32>(), finite(), any::<u64>())
            .prop_map(|(tick_hz, dt, tick)| { ServerControl::TickRate { tick_hz, dt, tick } }),
        (
            finite(),
            finite(),
            any::<u32>(),
            proptest::option::of(finite()),
            any::<u64>()
        )
            .prop_map(
                |(tick_ms_p50, tick_ms_p99, clients, process_cpu_s, snapshot_datagrams)| {
                    ServerControl::Stats {
                        tick_ms_p50,
                        tick_ms_p99,
                        clients,
                        process_cpu_s,
                        snapshot_datagrams,
                    }
                }
            ),
        ".{0,80}".prop_map(|reason| ServerControl::Kick { reason }),
        ".{0,80}".prop_map(|reason| ServerControl::Bye { reason }),
        any::<u64>().prop_map(|nonce| ServerControl::Pong { nonce }),
        (any::<bool>(), ".{0,200}").prop_map(|(ok, text)| ServerControl::AdminReply { ok, text }),
    ]
}

fn input() -> impl Strategy<Value = Input> {
    (
        any::<u32>(),
        any::<u64>(),
        [finite32(), finite32(), finite32()],
        any::<bool>(),
        any::<bool>(),
    )
        .prop_map(|(sequence, tick, movement, jump, grab)| Input {
            sequence,
            tick,
            movement,
            jump,
            grab,
        })
}

fn client_datagram() -> impl Strategy<Value = ClientDatagram> {
    (vec(input(), 0..=INPUT_HISTORY), any::<u64>()).prop_map(|(inputs, ack_snapshot_tick)| {
        ClientDatagram::Input {
            inputs,
            ack_snapshot_tick,
        }
    })
}

fn server_datagram() -> impl Strategy<Value = ServerDatagram> {
    let header = (
        any::<u64>(),
        finite(),
        any::<u64>(),
        any::<u32>(),
        any::<u16>(),
        any::<u16>(),
    )
        .prop_map(
            |(tick, time, baseline, ack_input, part, parts)| SnapshotHeader {
                tick,
                time,
                baseline,
                ack_input,
                part,
                parts,
            },
        );
    // The payload is the bit-packed part (its own round trips are in
    // `snapshot/codec.rs`); here it is opaque bytes.
    (header, vec(any::<u8>(), 0..300))
        .prop_map(|(header, payload)| ServerDatagram::Snapshot { header, payload })
}

/// Every strict prefix of `bytes` fails `decode`.
fn prefixes_fail<T>(bytes: &[u8], decode: impl Fn(&[u8]) -> Result<T, codec::ProtocolError>) {
    for cut in 0..bytes.len() {
        assert!(decode(&bytes[..cut]).is_err(), "prefix of {cut} bytes");
    }
}

/// The frame's payload, through the stream decoder.
fn unframe(frame: &[u8]) -> Vec<u8> {
    let mut decoder = FrameDecoder::new(MAX_CONTROL_FRAME);
    decoder.push(frame);
    decoder
        .next_frame()
        .expect("within limit")
        .expect("a whole frame")
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn client_control_round_trips(message in client_control()) {
        let frame = control::encode_frame(&message).expect("encode");
        let payload = unframe(&frame);
        let decoded = control::decode_client(&payload).expect("decode");
        prop_assert_eq!(&decoded, &message);
        prop_assert_eq!(control::encode_frame(&decoded).expect("re-encode"), frame);
        prefixes_fail(&payload, control::decode_client);
    }

    #[test]
    fn server_control_round_trips(message in server_control()) {
        let frame = control::encode_frame(&message).expect("encode");
        let payload = unframe(&frame);
        let decoded = control::decode_server(&payload).expect("decode");
        prop_assert_eq!(&decoded, &message);
        prop_assert_eq!(control::encode_frame(&decoded).expect("re-encode"), frame);
        prefixes_fail(&payload, control::decode_server);
    }

    #[test]
    fn client_datagram_round_trips(message in client_datagram()) {
        let bytes = datagram::encode_client(&message).expect("encode");
        let decoded = datagram::decode_client(&bytes).expect("decode");
        prop_assert_eq!(&decoded, &message);
        prop_assert_eq!(datagram::encode_client(&decoded).expect("re-encode"), bytes.clone());
        prefixes_fail(&bytes, datagram::decode_client);
    }

    #[test]
    fn server_datagram_round_trips(message in server_datagram()) {
        let bytes = codec::encode(&message, "server datagram").expect("encode");
        let decoded = datagram::decode_server(&bytes).expect("decode");
        prop_assert_eq!(&decoded, &message);
        prop_assert_eq!(codec::encode(&decoded, "server datagram").expect("re-encode"), bytes.clone());
        prefixes_fail(&bytes, datagram::decode_server);
    }
}
