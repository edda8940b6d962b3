//! Server core and client cores in one process over simulated links, with a
//! clock advanced by hand: the netcode test bench (quinn-proto's `Pair`, with
//! many clients).

use std::time::Duration;

use quiver_client::core::{ClientCore, ClientOptions, ClientTransmit};
use quiver_protocol::PROTOCOL_VERSION;
use quiver_protocol::control::ClientControl;
use quiver_protocol::datagram::{self, ClientDatagram, Input};
use quiver_scene::{Scene, library};
use quiver_server::core::{ClientId, ServerConfig, ServerCore, Transmit};

use crate::link::{Link, LinkConfig, StreamLink};

/// The datagram size the simulated path allows (a 1,200-byte QUIC path).
pub const MAX_DATAGRAM: usize = 1160;

/// A server core on the default scene (`playground`) with room for
/// `max_clients`, at a fixed tick rate (no adaptive slow-down: the harness's
/// clock is not the machine's): what the netcode tests play on.
pub fn playground_server(max_clients: usize) -> ServerCore {
    let source = library::builtin(library::DEFAULT).expect("the default scene");
    let world = Scene::from_str(source, library::DEFAULT)
        .and_then(|s| s.build())
        .expect("the default scene builds");
    let config = ServerConfig {
        max_clients,
        adaptive_tick_rate: false,
        ..ServerConfig::default()
    };
    ServerCore::new(config, source.to_string(), world).expect("server")
}

/// Joins `players` in-memory players (no links: their datagrams are handed
/// to the core by the caller) named `bot0`, `bot1`, …; returns each one's id
/// and the direction it pushes in, one of its own.
pub fn join_pushers(server: &mut ServerCore, players: usize) -> Vec<(ClientId, [f32; 3])> {
    let mut joined = Vec::with_capacity(players);
    for i in 0..players {
        let client = server.connect(Duration::ZERO, MAX_DATAGRAM);
        server.handle_control(
            Duration::ZERO,
            client,
            ClientControl::Hello {
                version: PROTOCOL_VERSION,
                name: format!("bot{i}"),
                token: None,
            },
        );
        let angle = i as f32 * 0.618;
        joined.push((client, [angle.cos(), 0.0, angle.sin()]));
    }
    while server.poll_transmit().is_some() {}
    joined
}

/// [`join_pushers`], with the one input datagram each player sends every
/// tick. What the server measurements play with.
pub fn join_players(server: &mut ServerCore, players: usize) -> Vec<(ClientId, Vec<u8>)> {
    join_pushers(server, players)
        .into_iter()
        .map(|(client, movement)| (client, push_datagram(1, 1, movement, 0)))
        .collect()
}

/// One input datagram of a pusher: input `sequence` for `tick`, moving
/// along `movement`, acknowledging snapshot `ack`.
pub fn push_datagram(sequence: u32, tick: u64, movement: [f32; 3], ack: u64) -> Vec<u8> {
    let input = Input {
        sequence,
        tick,
        movement,
        jump: false,
        grab: false,
    };
    datagram::encode_client(&ClientDatagram::Input {
        inputs: vec![input],
        ack_snapshot_tick: ack,
    })
    .expect("an input datagram encodes")
}

/// Something a core handed out, as [`Harness::step_observed`] shows it.
#[derive(Clone, Copy, Debug)]
pub enum Sent<'a> {
    Client(&'a ClientTransmit),
    Server(&'a Transmit),
}

/// One client and its links.
#[derive(Debug)]
pub struct Peer {
    pub id: ClientId,
    pub core: ClientCore,
    pub up: Link,
    pub down: Link,
    up_stream: StreamLink,
    down_stream: StreamLink,
    /// False once either side closed the connection.
    pub connected: bool,
    /// Whether this client still speaks (false: it vanished without a word).
    pub alive: bool,
    pub close_reason: Option<String>,
}

#[derive(Debug)]
pub struct Harness {
    pub server: ServerCore,
    pub peers: Vec<Peer>,
    pub now: Duration,
    seed: u64,
}

impl Harness {
    pub fn new(server: ServerCore, seed: u64) -> Self {
        Self {
            server,
            peers: Vec::new(),
            now: Duration::ZERO,
            seed,
        }
    }

    /// Connects a client whose links behave as `link` both ways.
    pub fn add_client(&mut self, name: &str, link: LinkConfig) -> usize {
        self.add_client_with(name, link, ClientOptions::default())
    }

    /// Connects a client with `options` whose links behave as `link` both ways.
    pub fn add_client_with(
        &mut self,
        name: &str,
        link: LinkConfig,
        options: ClientOptions,
    ) -> usize {
        let id = self.server.connect(self.now, MAX_DATAGRAM);
        let index = self.peers.len();
        let seed = self
            .seed
            .wrapping_mul(1_000_003)
            .wrapping_add(index as u64 * 2);
        self.peers.push(Peer {
            id,
            core: ClientCore::with_options(self.now, name, None, options),
            up: Link::new(link, seed),
            down: Link::new(link, seed + 1),
            up_stream: StreamLink::new(link.latency),
            down_stream: StreamLink::new(link.latency),
            connected: true,
            alive: true,
            close_reason: None,
        });
        index
    }

    /// Advances time by `dt`: clients' output crosses the links, the server
    /// ticks, the server's output crosses back.
    pub fn step(&mut self, dt: Duration) {
        self.step_observed(dt, |_| {});
    }

    /// [`Harness::step`], showing `seen` everything the cores hand out before
    /// the links carry it (lost or not).
    pub fn step_observed(&mut self, dt: Duration, mut seen: impl FnMut(Sent<'_>)) {
        self.now += dt;
        let now = self.now;
        for peer in &mut self.peers {
            while let Some(t) = peer.core.poll_transmit() {
                seen(Sent::Client(&t));
                if !peer.connected || !peer.alive {
                    continue;
                }
                match t {
                    ClientTransmit::Control(frame) => peer.up_stream.send(now, frame),
                    ClientTransmit::Datagram(bytes) => peer.up.send(now, bytes),
                    ClientTransmit::Close(_) => {}
                }
            }
            for chunk in peer.up_stream.receive(now) {
                if peer.connected {
                    self.server.handle_stream_bytes(now, peer.id, &chunk);
                }
            }
            for datagram in peer.up.receive(now) {
                if peer.connected {
                    self.server.handle_datagram(now, peer.id, &datagram);
                }
            }
        }
        self.server.tick(now);
        while let Some(t) = self.server.poll_transmit() {
            seen(Sent::Server(&t));
            let (client, action) = match t {
                Transmit::Datagram { client, bytes } => (client, Some((false, bytes.to_vec()))),
                Transmit::Control { client, frame } => (client, Some((true, frame))),
                Transmit::Close { client, reason } => {
                    if let Some(peer) = self.peers.iter_mut().find(|p| p.id == client) {
                        peer.connected = false;
                        peer.close_reason = Some(reason);
                    }
                    (client, None)
                }
            };
            if let (Some((reliable, bytes)), Some(peer)) =
                (action, self.peers.iter_mut().find(|p| p.id == client))
            {
                if reliable {
                    peer.down_stream.send(now, bytes);
                } else {
                    peer.down.send(now, bytes);
                }
            }
        }
        for peer in &mut self.peers {
            // A closed connection still delivers what was sent before the close.
            for chunk in peer.down_stream.receive(now) {
                peer.core.handle_stream_bytes(now, &chunk);
            }
            for datagram in peer.down.receive(now) {
                if peer.connected && peer.alive {
                    peer.core.handle_datagram(now, &datagram);
                }
            }
        }
    }

    /// Runs `duration` in steps of `dt`, calling `each` before every step.
    pub fn run(&mut self, duration: Duration, dt: Duration, mut each: impl FnMut(&mut Harness)) {
        let end = self.now + duration;
        while self.now < end {
            each(self);
            self.step(dt);
        }
    }
}
