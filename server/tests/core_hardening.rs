//! The server core against bad and hostile input, bytes handed in by hand (no
//! sockets): connect tokens, admin rights, whose avatar an input moves, NaN
//! inputs, floods and garbage. Every refusal is a `Kick` with a reason and a
//! counter.

use std::time::Duration;

use quiver_physics::ParticleId;
use quiver_protocol::PROTOCOL_VERSION;
use quiver_protocol::control::{self, AdminCommand, ClientControl, ServerControl};
use quiver_protocol::datagram::{self, ClientDatagram, Input};
use quiver_protocol::token::{self, TokenClaims, TokenSecret};
use quiver_scene::Scene;
use quiver_server::core::{
    Authenticator, ClientId, RateLimits, ServerConfig, ServerCore, Transmit,
};

const FLOOR_SCENE: &str = r#"
[world]
iterations = 4

[[particle]]
position = [0.0, 0.0, 0.0]
mass = 0
name = "anchor"

[[constraint]]
kind = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]
"#;

const NOW_UNIX: u64 = 1_000_000;

fn server(config: ServerConfig) -> ServerCore {
    let scene = Scene::from_str(FLOOR_SCENE, "floor").expect("test scene parses");
    let world = scene.build().expect("test scene builds");
    ServerCore::new(config, FLOOR_SCENE.to_string(), world).expect("valid server")
}

fn secret() -> TokenSecret {
    TokenSecret::new(vec![0x5a; 32]).expect("32 bytes")
}

fn token_for(client_id: u64, name: &str, expires: u64, nonce: u8, key: &TokenSecret) -> String {
    let claims = TokenClaims {
        client_id,
        name: name.into(),
        expires,
        nonce: [nonce; 16],
    };
    token::issue(&claims, key).expect("issue")
}

fn secured_server() -> ServerCore {
    let mut core = server(ServerConfig::default());
    core.set_authenticator(Some(Authenticator::new(secret())));
    core.set_unix_time(NOW_UNIX);
    core
}

fn hello(core: &mut ServerCore, client: ClientId, name: &str, token: Option<String>) {
    let frame = control::encode_frame(&ClientControl::Hello {
        version: PROTOCOL_VERSION,
        name: name.into(),
        token,
    })
    .expect("encode");
    core.handle_stream_bytes(Duration::ZERO, client, &frame);
}

/// What the core queued for `client`: control messages, and whether it closed.
fn outcome(core: &mut ServerCore, client: ClientId) -> (Vec<ServerControl>, Option<String>) {
    let mut messages = Vec::new();
    let mut closed = None;
    let mut others = Vec::new();
    while let Some(t) = core.poll_transmit() {
        match t {
            Transmit::Control { client: c, frame } if c == client => {
                messages.push(control::decode_server(&frame[4..]).expect("server frames decode"));
            }
            Transmit::Close { client: c, reason } if c == client => closed = Some(reason),
            other => others.push(other),
        }
    }
    (messages, closed)
}

/// Joins `client` and returns its avatar, or the kick reason.
fn join(
    core: &mut ServerCore,
    name: &str,
    token: Option<String>,
) -> (ClientId, Result<u32, String>) {
    let client = core.connect(Duration::ZERO, 1200);
    hello(core, client, name, token);
    let (messages, closed) = outcome(core, client);
    for m in &messages {
        match m {
            ServerControl::Welcome(w) => return (client, Ok(w.avatar)),
            ServerControl::Kick { reason } => return (client, Err(reason.clone())),
            _ => {}
        }
    }
    (client, Err(closed.unwrap_or_else(|| "no answer".into())))
}

#[test]
fn a_connect_token_admits_once_per_client_id_and_every_refusal_says_why() {
    let mut core = secured_server();
    let key = secret();
    let valid = token_for(7, "ada", NOW_UNIX + 300, 1, &key);
    let (first, joined) = join(&mut core, "ada", Some(valid.clone()));
    assert!(joined.is_ok(), "{joined:?}");

    let refusal = |core: &mut ServerCore, name: &str, token: Option<String>| {
        join(core, name, token).1.expect_err("refused")
    };
    let r = refusal(&mut core, "ada", Some(valid));
    assert!(r.contains("already used"), "{r}");
    let r = refusal(
        &mut core,
        "ada",
        Some(token_for(7, "ada", NOW_UNIX + 300, 2, &key)),
    );
    assert!(r.contains("client id 7 is already connected"), "{r}");
    let r = refusal(
        &mut core,
        "bob",
        Some(token_for(8, "bob", NOW_UNIX - 5, 3, &key)),
    );
    assert!(r.contains("expired 5 s ago"), "{r}");
    let other = TokenSecret::new(vec![1; 32]).expect("32 bytes");
    let r = refusal(
        &mut core,
        "bob",
        Some(token_for(8, "bob", NOW_UNIX + 300, 4, &other)),
    );
    assert!(r.contains("signature is not valid"), "{r}");
    let r = refusal(&mut core, "bob", None);
    assert!(r.contains("needs a connect token"), "{r}");
    let r = refusal(&mut core, "bob", Some("not hex at all".into()));
    assert!(r.contains("malformed"), "{r}");
    let r = refusal(
        &mut core,
        "eve",
        Some(token_for(9, "bob", NOW_UNIX + 300, 5, &key)),
    );
    assert!(r.contains("not the connect token's name"), "{r}");

    let c = core.counters();
    assert_eq!(
        (
            c.joins,
            c.tokens_reused,
            c.client_id_in_use,
            c.tokens_expired,
            c.tokens_invalid,
            c.tokens_missing
        ),
        (1, 1, 1, 1, 3, 1)
    );
    assert_eq!(core.players(), 1);

    // The first session leaves; the same player comes back with a fresh token.
    core.disconnect(first, "gone");
    let (_, again) = join(
        &mut core,
        "ada",
        Some(token_for(7, "ada", NOW_UNIX + 300, 6, &key)),
    );
    assert!(again.is_ok(), "{again:?}");
}

#[test]
fn without_a_clock_a_secured_server_admits_no_one() {
    let mut core = server(ServerConfig::default());
    core.set_authenticator(Some(Authenticator::new(secret())));
    let token = token_for(7, "ada", u64::MAX, 1, &secret());
    let (_, joined) = join(&mut core, "ada", Some(token));
    assert!(joined.expect_err("no clock").contains("clock"));
}

#[test]
fn the_admin_token_admits_and_only_its_holder_may_give_orders() {
    let mut core = secured_server();
    core.set_admin_token(Some("admin-token-of-the-test".into()));
    let (admin, joined) = join(&mut core, "op", Some("admin-token-of-the-test".into()));
    assert!(
        joined.is_ok(),
        "the admin needs no connect token: {joined:?}"
    );
    let (player, joined) = join(
        &mut core,
        "ada",
        Some(token_for(1, "ada", NOW_UNIX + 60, 1, &secret())),
    );
    assert!(joined.is_ok());

    // The player tries to kick the admin: it is the one kicked.
    let order = control::encode_frame(&ClientControl::Admin(AdminCommand::Kick {
        client: admin,
        reason: "mine now".into(),
    }))
    .expect("encode");
    core.handle_stream_bytes(Duration::ZERO, player, &order);
    let (_, closed) = outcome(&mut core, player);
    assert!(closed.expect("player kicked").contains("admin token"));
    assert!(core.session(admin).is_some());
    assert_eq!(core.counters().admin_refused, 1);

    let order = control::encode_frame(&ClientControl::Admin(AdminCommand::SetTickRate { hz: 30 }))
        .expect("encode");
    core.handle_stream_bytes(Duration::ZERO, admin, &order);
    assert_eq!(core.tick_hz(), 30);
}

fn input(sequence: u32, tick: u64, movement: [f32; 3]) -> Input {
    Input {
        sequence,
        tick,
        movement,
        jump: false,
        grab: false,
    }
}

fn send(core: &mut ServerCore, client: ClientId, now: Duration, inputs: Vec<Input>) {
    let bytes = datagram::encode_client(&ClientDatagram::Input {
        inputs,
        ack_snapshot_tick: 0,
    })
    .expect("encode");
    core.handle_datagram(now, client, &bytes);
}

fn horizontal(core: &ServerCore, avatar: u32) -> (f64, f64) {
    let p = core
        .world()
        .position(ParticleId(avatar))
        .expect("avatar exists");
    (p.x, p.z)
}

#[test]
fn a_player_moves_only_its_own_avatar() {
    let mut core = server(ServerConfig::default());
    let (_, a) = join(&mut core, "a", None);
    let (b_client, b) = join(&mut core, "b", None);
    let (a, b) = (a.expect("a joins"), b.expect("b joins"));
    let a_start = horizontal(&core, a);
    let b_start = horizontal(&core, b);
    for step in 1..=60u32 {
        let now = Duration::from_secs_f64(f64::from(step) / 60.0);
        let tick = core.tick_count() + 1;
        // Away from a (b spawns on the spiral at -x of a).
        send(
            &mut core,
            b_client,
            now,
            vec![input(step, tick, [-1.0, 0.0, 0.0])],
        );
        core.step_once();
    }
    assert!(core.counters().inputs_applied >= 59);
    assert_eq!(
        horizontal(&core, a),
        a_start,
        "a's avatar never moved sideways"
    );
    let moved = b_start.0 - horizontal(&core, b).0;
    assert!(moved > 0.1, "b's avatar moved {moved} m");
}

#[test]
fn nan_infinite_and_absurd_inputs_never_reach_the_world() {
    let mut core = server(ServerConfig::default());
    let (client, avatar) = join(&mut core, "x", None);
    let avatar = avatar.expect("joins");
    let start = horizontal(&core, avatar);
    let bad = [
        [f32::NAN, 0.0, 0.0],
        [0.0, f32::INFINITY, 0.0],
        [f32::NEG_INFINITY, 0.0, f32::NAN],
        [1e30, 0.0, 0.0],
        [0.0, 0.0, -1e4],
    ];
    let mut sequence = 0;
    for step in 0..30u64 {
        let tick = core.tick_count() + 1;
        let inputs = bad
            .iter()
            .map(|&m| {
                sequence += 1;
                input(sequence, tick, m)
            })
            .collect();
        send(&mut core, client, Duration::from_millis(step * 16), inputs);
        core.step_once();
    }
    assert_eq!(core.counters().inputs_invalid, 30 * bad.len() as u64);
    assert_eq!(core.counters().inputs_applied, 0);
    assert_eq!(horizontal(&core, avatar), start);
    assert!(
        core.world()
            .particles()
            .positions()
            .iter()
            .all(|p| p.is_finite())
    );
}

#[test]
fn a_flood_of_inputs_closes_the_connection_with_a_reason() {
    let limits = RateLimits {
        inputs_per_sec: 100,
        ..RateLimits::default()
    };
    let mut core = server(ServerConfig {
        limits,
        ..ServerConfig::default()
    });
    let (quiet, _) = join(&mut core, "quiet", None);
    let (loud, _) = join(&mut core, "loud", None);
    // 200 in the burst allowance (2 s at 100/s), then one too many.
    for sequence in 1..=200 {
        send(
            &mut core,
            loud,
            Duration::ZERO,
            vec![input(sequence, 1, [0.0; 3])],
        );
    }
    assert!(core.session(loud).is_some(), "a burst is not a flood");
    send(
        &mut core,
        loud,
        Duration::ZERO,
        vec![input(201, 1, [0.0; 3])],
    );
    let (messages, closed) = outcome(&mut core, loud);
    assert!(messages.contains(&ServerControl::Kick {
        reason: "flooding: more than 100 input datagrams per second".into()
    }));
    assert!(closed.is_some());
    assert!(core.session(loud).is_none());
    assert!(core.session(quiet).is_some());
    assert_eq!(core.counters().flood_kicks, 1);
}

#[test]
fn a_flood_of_stream_bytes_closes_the_connection() {
    let mut core = server(ServerConfig::default());
    let (client, _) = join(&mut core, "x", None);
    // 200 KiB at once (the start of a frame that never ends): over the
    // 2 s burst of 64 KiB/s.
    let mut bytes = (100_000u32).to_le_bytes().to_vec();
    bytes.extend(std::iter::repeat_n(0u8, 200 * 1024));
    core.handle_stream_bytes(Duration::ZERO, client, &bytes);
    let (_, closed) = outcome(&mut core, client);
    assert!(closed.expect("closed").contains("bytes per second"));
    assert_eq!(core.counters().flood_kicks, 1);
}

#[test]
fn garbage_datagrams_are_counted_and_dropped_then_the_sender_closed() {
    let mut core = server(ServerConfig::default());
    let (client, _) = join(&mut core, "x", None);
    let garbage: [&[u8]; 4] = [&[], &[0xff; 7], &[0, 9, 1, 2], &[0x01; 1100]];
    for bytes in garbage {
        core.handle_datagram(Duration::ZERO, client, bytes);
    }
    assert_eq!(core.counters().datagrams_malformed, 4);
    assert!(
        core.session(client).is_some(),
        "a few bad datagrams are dropped"
    );
    for _ in 0..10 {
        core.handle_datagram(Duration::ZERO, client, &[0xff; 3]);
    }
    let (_, closed) = outcome(&mut core, client);
    assert!(
        closed
            .expect("closed")
            .contains("malformed datagrams per second")
    );
    assert_eq!(core.counters().garbage_kicks, 1);
    assert_eq!(core.counters().datagrams_malformed, 9);
}

#[test]
fn a_wrong_protocol_version_or_an_oversized_hello_is_refused() {
    let mut core = server(ServerConfig::default());
    let client = core.connect(Duration::ZERO, 1200);
    let frame = control::encode_frame(&ClientControl::Hello {
        version: PROTOCOL_VERSION + 1,
        name: "future".into(),
        token: None,
    })
    .expect("encode");
    core.handle_stream_bytes(Duration::ZERO, client, &frame);
    let (_, closed) = outcome(&mut core, client);
    assert!(closed.expect("closed").contains("protocol version"));

    let client = core.connect(Duration::ZERO, 1200);
    let mut huge = (control::MAX_CLIENT_CONTROL_FRAME as u32 + 1)
        .to_le_bytes()
        .to_vec();
    huge.extend([0u8; 16]);
    core.handle_stream_bytes(Duration::ZERO, client, &huge);
    let (_, closed) = outcome(&mut core, client);
    assert!(closed.expect("closed").contains("exceeds the limit"));
    assert_eq!(core.counters().control_malformed, 1);
}

#[test]
fn a_hello_trickled_byte_by_byte_is_cut_off_after_the_hello_timeout() {
    let mut core = server(ServerConfig::default());
    let slow = core.connect(Duration::ZERO, 1200);
    let frame = control::encode_frame(&ClientControl::Hello {
        version: PROTOCOL_VERSION,
        name: "slowloris".into(),
        token: None,
    })
    .expect("encode");
    // One byte a second: never idle, never done.
    for (second, byte) in frame[..frame.len() - 1].iter().enumerate().take(7) {
        let now = Duration::from_secs(second as u64);
        core.handle_stream_bytes(now, slow, &[*byte]);
        core.tick(now);
    }
    let (_, closed) = outcome(&mut core, slow);
    assert_eq!(closed.as_deref(), Some("not welcomed within 5 s"));
    assert_eq!(core.counters().hello_timeouts, 1);
    // A prompt Hello is not affected.
    let (_, joined) = join(&mut core, "prompt", None);
    assert!(joined.is_ok());
}

#[test]
fn a_scene_whose_welcome_a_client_would_refuse_is_refused_at_load() {
    // Valid TOML and a valid world, but the scene's text (carried in every
    // `Welcome`) is over the client's frame limit.
    let source = format!(
        "{FLOOR_SCENE}\n# {}\n",
        "x".repeat(quiver_protocol::MAX_CONTROL_FRAME)
    );
    let scene = Scene::from_str(&source, "huge").expect("the scene parses");
    let world = scene.build().expect("the scene builds");
    let err = ServerCore::new(ServerConfig::default(), source, world)
        .expect_err("a Welcome over the limit");
    let text = err.to_string();
    assert!(
        text.contains("too large for clients") && text.contains("16777216"),
        "{text}"
    );
}
