//! A server core with many in-memory players and no clients behind them: what
//! the server's tick bench and the callgrind count of a snapshot tick run.
//!
//! Every player sends one input datagram per tick (pushing in a direction of
//! its own) that acknowledges the newest snapshot it was sent, as a client on
//! loopback would: its ack reaches the server before the next snapshot, so
//! deltas, held state and baselines work as they do in a load test. The
//! clock advances one tick per step, so the per-connection rate limits see
//! 60 inputs a second and keep every player.

use std::collections::HashMap;
use std::time::Duration;

use quiver_scene::{Scene, library};
use quiver_server::core::{ClientId, ServerConfig, ServerCore, Transmit};

use crate::harness;

/// One tick at 60 Hz.
pub const TICK: Duration = Duration::from_micros(16_667);

/// What one tick sent.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Sent {
    pub datagrams: usize,
    pub bytes: usize,
    /// Players sent a snapshot.
    pub clients: usize,
}

/// A server and its players' inputs.
#[derive(Debug)]
pub struct Crowd {
    pub server: ServerCore,
    players: Vec<(ClientId, [f32; 3])>,
    pub now: Duration,
    sequence: u32,
    /// Per player: the newest snapshot tick it was sent, which its next
    /// inputs acknowledge.
    newest_snapshot: HashMap<ClientId, u64>,
    /// The players sent a snapshot on the last tick, and that tick (filed
    /// in `newest_snapshot` by `prepare`, outside what is timed).
    served: (u64, Vec<ClientId>),
    /// This tick's input datagram of each player.
    inputs: Vec<Vec<u8>>,
}

impl Crowd {
    /// `scene` (built-in) with `players` joined under `config` with the
    /// scene's settings over it as `quiver-server` applies them (its avatar,
    /// spawn points and interest radius; `max_clients` raised to fit the
    /// players; the adaptive tick rate off, since this clock is not the
    /// machine's), after `settle` ticks in which the players spread out
    /// from their spawn points.
    pub fn new(scene: &str, players: usize, mut config: ServerConfig, settle: usize) -> Self {
        let source = library::builtin(scene).expect("a built-in scene");
        let scene = Scene::from_str(source, scene).expect("the scene loads");
        config
            .apply_scene(&scene)
            .expect("the scene's settings hold");
        let world = scene.build().expect("the scene builds");
        config.max_clients = config.max_clients.max(players);
        config.adaptive_tick_rate = false;
        let mut server = ServerCore::new(config, source.to_string(), world).expect("a server");
        let joined = harness::join_pushers(&mut server, players);
        assert_eq!(server.players(), players, "every player joined");
        let mut crowd = Self {
            server,
            players: joined,
            now: Duration::ZERO,
            sequence: 0,
            newest_snapshot: HashMap::new(),
            served: (0, Vec::new()),
            inputs: Vec::new(),
        };
        for _ in 0..settle {
            crowd.prepare();
            crowd.step();
        }
        crowd
    }

    pub fn players(&self) -> usize {
        self.players.len()
    }

    /// Encodes the next tick's inputs (outside what a bench times).
    pub fn prepare(&mut self) {
        self.sequence += 1;
        let tick = self.server.tick_count() + 1;
        let (served_tick, served) = &mut self.served;
        for client in served.drain(..) {
            self.newest_snapshot.insert(client, *served_tick);
        }
        let acks = &self.newest_snapshot;
        self.inputs = self
            .players
            .iter()
            .map(|&(client, movement)| {
                let ack = acks.get(&client).copied().unwrap_or(0);
                harness::push_datagram(self.sequence, tick, movement, ack)
            })
            .collect();
    }

    /// One tick: the prepared inputs handed in, one step (with the
    /// snapshots of the players whose turn it is), and everything it
    /// queued drained.
    pub fn step(&mut self) -> Sent {
        self.step_with(|_, _| {})
    }

    /// [`Crowd::step`], handing each datagram sent to `each` with its client.
    pub fn step_with(&mut self, mut each: impl FnMut(ClientId, &[u8])) -> Sent {
        self.now += TICK;
        for ((client, _), bytes) in self.players.iter().zip(&self.inputs) {
            self.server.handle_datagram(self.now, *client, bytes);
        }
        self.server.step_once();
        let mut sent = Sent::default();
        self.served.0 = self.server.tick_count();
        while let Some(t) = self.server.poll_transmit() {
            if let Transmit::Datagram { client, bytes } = t {
                each(client, &bytes);
                sent.datagrams += 1;
                sent.bytes += bytes.len();
                if self.served.1.last() != Some(&client) {
                    self.served.1.push(client);
                }
            }
        }
        sent.clients = self.served.1.len();
        sent
    }
}
