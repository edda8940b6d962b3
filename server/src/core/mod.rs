//! The server's logic as a state machine with no I/O and no clock (the model is
//! quinn-proto): the driver hands in bytes and `now` and takes back what to send.
//!
//! - [`ServerCore::connect`] / [`ServerCore::disconnect`]: a transport connection opened / closed;
//! - [`ServerCore::handle_stream_bytes`]: bytes of the client's reliable control stream;
//! - [`ServerCore::handle_datagram`]: one unreliable datagram;
//! - [`ServerCore::tick`]: run the fixed steps that are due, send snapshots;
//! - [`ServerCore::poll_transmit`]: the next thing to send;
//! - [`ServerCore::next_deadline`]: when to call `tick` again.

mod avatars;
pub mod clock;
pub mod config;
mod hello;
mod interest;
pub mod limits;
mod persist;
mod priority;
mod selective;
mod session;
mod snapshot;
mod stepping;

use std::collections::{BTreeMap, VecDeque};
use std::time::Duration;

use quiver_physics::World;
use quiver_protocol::ProtocolError;
use quiver_protocol::control::{self, AdminCommand, ClientControl, ServerControl};
use quiver_protocol::datagram::{self, ClientDatagram};
use quiver_protocol::describe::SceneDescription;
use quiver_protocol::stats::Histogram;

use crate::auth::Authenticator;

pub use avatars::AvatarPool;
pub use clock::TickClock;
pub use config::{AvatarConfig, ConfigError, ServerConfig};
pub use limits::RateLimits;
pub use persist::{ResumeError, STATE_FORMAT, SavedState, scene_digest};
pub use session::{ClientId, Phase, Session};
pub use snapshot::capture as capture_snapshot;
use snapshot::{SnapshotLayout, SnapshotRing};

/// Something for the driver to send.
#[derive(Clone, Debug, PartialEq)]
pub enum Transmit {
    /// An unreliable datagram (snapshot parts after the first are shared by
    /// every client: clones of one `Bytes`).
    Datagram {
        client: ClientId,
        bytes: bytes::Bytes,
    },
    /// A framed control message for the client's reliable stream.
    Control { client: ClientId, frame: Vec<u8> },
    /// Close the connection after flushing its stream; `reason` is human-readable.
    Close { client: ClientId, reason: String },
}

/// What the server has seen, for operators and tests.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    pub joins: u64,
    pub leaves: u64,
    pub refused: u64,
    pub timeouts: u64,
    pub datagrams_received: u64,
    pub datagrams_malformed: u64,
    pub datagrams_unexpected: u64,
    pub control_malformed: u64,
    pub inputs_applied: u64,
    pub snapshot_datagrams: u64,
    pub ticks: u64,
    pub tick_rate_changes: u64,
    /// `Hello` refusals by the connect-token check.
    pub tokens_missing: u64,
    pub tokens_invalid: u64,
    pub tokens_expired: u64,
    pub tokens_reused: u64,
    pub client_id_in_use: u64,
    /// Admin commands from sessions without the admin token.
    pub admin_refused: u64,
    /// Inputs dropped for a movement that is not finite or absurd.
    pub inputs_invalid: u64,
    /// Connections closed for flooding past a rate limit.
    pub flood_kicks: u64,
    /// Connections closed for sending too many malformed datagrams.
    pub garbage_kicks: u64,
    /// Connections closed for not completing `Hello` in time.
    pub hello_timeouts: u64,
    /// Snapshots the codec refused (a bug if ever non-zero): not sent.
    pub snapshots_unencodable: u64,
}

impl Counters {
    /// Every counter by name, for the operator's `status`.
    pub fn named(&self) -> [(&'static str, u64); 23] {
        [
            ("joins", self.joins),
            ("leaves", self.leaves),
            ("refused", self.refused),
            ("timeouts", self.timeouts),
            ("datagrams_received", self.datagrams_received),
            ("datagrams_malformed", self.datagrams_malformed),
            ("datagrams_unexpected", self.datagrams_unexpected),
            ("control_malformed", self.control_malformed),
            ("inputs_applied", self.inputs_applied),
            ("snapshot_datagrams", self.snapshot_datagrams),
            ("ticks", self.ticks),
            ("tick_rate_changes", self.tick_rate_changes),
            ("tokens_missing", self.tokens_missing),
            ("tokens_invalid", self.tokens_invalid),
            ("tokens_expired", self.tokens_expired),
            ("tokens_reused", self.tokens_reused),
            ("client_id_in_use", self.client_id_in_use),
            ("admin_refused", self.admin_refused),
            ("inputs_invalid", self.inputs_invalid),
            ("flood_kicks", self.flood_kicks),
            ("garbage_kicks", self.garbage_kicks),
            ("hello_timeouts", self.hello_timeouts),
            ("snapshots_unencodable", self.snapshots_unencodable),
        ]
    }
}

/// Errors building a server.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("the world refused the avatars: {0}")]
    Physics(#[from] quiver_physics::PhysicsError),
    #[error(transparent)]
    Protocol(#[from] ProtocolError),
}

/// The authoritative server.
#[derive(Debug)]
pub struct ServerCore {
    config: ServerConfig,
    world: World,
    scene_source: String,
    description: SceneDescription,
    /// The scene's particles come first; the avatars follow.
    scene_particles: usize,
    avatars: AvatarPool,
    sessions: BTreeMap<ClientId, Session>,
    next_client: ClientId,
    tick_hz: u32,
    tick: u64,
    clock: TickClock,
    next_snapshot_time: f64,
    layout: SnapshotLayout,
    /// Recent snapshots, the baselines of clients' deltas.
    ring: SnapshotRing,
    outbox: VecDeque<Transmit>,
    counters: Counters,
    /// Tick cost (ms) since the last stats message, and over the whole run.
    tick_ms: Histogram,
    tick_ms_total: Histogram,
    recent_tick_ms: VecDeque<f64>,
    last_stats: Duration,
    calm_windows: u32,
    admin_token: Option<String>,
    /// Connect tokens required when set (see [`crate::auth`]).
    auth: Option<Authenticator>,
    /// Wall-clock time (unix seconds) as the driver last told it.
    unix_time: Option<u64>,
}

impl ServerCore {
    /// A server running `world` (built from `scene_source`), with room for
    /// `config.max_clients` avatars.
    pub fn new(
        config: ServerConfig,
        scene_source: String,
        mut world: World,
    ) -> Result<Self, ServerError> {
        config.validate()?;
        world.set_dt(1.0 / f64::from(config.tick_hz))?;
        let scene_particles = world.particle_count();
        let avatars = AvatarPool::new(&mut world, config.max_clients, &config.avatar)?;
        let description = SceneDescription::of(&world);
        let layout = SnapshotLayout::of(&world);
        Ok(Self {
            tick_hz: config.tick_hz,
            clock: TickClock::new(config.tick_hz),
            config,
            world,
            scene_source,
            description,
            scene_particles,
            avatars,
            sessions: BTreeMap::new(),
            next_client: 1,
            tick: 0,
            next_snapshot_time: 0.0,
            layout,
            ring: SnapshotRing::default(),
            outbox: VecDeque::new(),
            counters: Counters::default(),
            tick_ms: Histogram::default(),
            tick_ms_total: Histogram::default(),
            recent_tick_ms: VecDeque::new(),
            last_stats: Duration::ZERO,
            calm_windows: 0,
            admin_token: None,
            auth: None,
            unix_time: None,
        })
    }

    /// Sessions presenting this token in `Hello` may send admin commands (and
    /// need no connect token).
    pub fn set_admin_token(&mut self, token: Option<String>) {
        self.admin_token = token;
    }

    /// With an authenticator, `Hello` needs a valid connect token.
    pub fn set_authenticator(&mut self, auth: Option<Authenticator>) {
        self.auth = auth;
    }

    pub fn requires_token(&self) -> bool {
        self.auth.is_some()
    }

    /// The wall-clock time (unix seconds) that tokens' expiry is judged by;
    /// the driver sets it before handing in stream bytes.
    pub fn set_unix_time(&mut self, unix_secs: u64) {
        self.unix_time = Some(unix_secs);
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn tick_count(&self) -> u64 {
        self.tick
    }

    pub fn tick_hz(&self) -> u32 {
        self.tick_hz
    }

    pub fn max_clients(&self) -> usize {
        self.config.max_clients
    }

    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Tick cost in milliseconds over the whole run.
    pub fn tick_ms_total(&self) -> &Histogram {
        &self.tick_ms_total
    }

    pub fn session(&self, client: ClientId) -> Option<&Session> {
        self.sessions.get(&client)
    }

    pub fn players(&self) -> usize {
        self.sessions
            .values()
            .filter(|s| s.phase == Phase::Playing)
            .count()
    }

    pub fn clients(&self) -> impl Iterator<Item = ClientId> + '_ {
        self.sessions.keys().copied()
    }

    /// A transport connection opened; returns its id. `max_datagram` is the
    /// largest datagram the path takes (quinn's `max_datagram_size`).
    pub fn connect(&mut self, now: Duration, max_datagram: usize) -> ClientId {
        let id = self.next_client;
        self.next_client = self.next_client.wrapping_add(1).max(1);
        self.sessions
            .insert(id, Session::new(id, now, max_datagram, self.config.limits));
        id
    }

    /// The path's datagram limit changed.
    pub fn set_max_datagram(&mut self, client: ClientId, max_datagram: usize) {
        if let Some(s) = self.sessions.get_mut(&client) {
            s.max_datagram = max_datagram;
        }
    }

    /// The transport connection is gone (closed by either side, or lost).
    pub fn disconnect(&mut self, client: ClientId) {
        if let Some(session) = self.sessions.remove(&client) {
            if let (Some(auth), Some(id)) = (&mut self.auth, session.token_client_id) {
                auth.release(id, client);
            }
            if let Some(avatar) = session.avatar {
                // Parking cannot fail for a particle the pool made.
                let _ = self.avatars.release(&mut self.world, avatar);
            }
            if session.phase == Phase::Playing {
                self.counters.leaves += 1;
            }
        }
    }

    /// Sends `Kick { reason }` and closes.
    pub fn kick(&mut self, client: ClientId, reason: &str) {
        if !self.sessions.contains_key(&client) {
            return;
        }
        self.send_control(
            client,
            &ServerControl::Kick {
                reason: reason.to_string(),
            },
        );
        self.outbox.push_back(Transmit::Close {
            client,
            reason: reason.to_string(),
        });
        self.disconnect(client);
    }

    /// Tells every client `Bye` and closes them all (shutdown).
    pub fn shutdown(&mut self, reason: &str) {
        let clients: Vec<ClientId> = self.sessions.keys().copied().collect();
        for client in clients {
            self.send_control(
                client,
                &ServerControl::Bye {
                    reason: reason.to_string(),
                },
            );
            self.outbox.push_back(Transmit::Close {
                client,
                reason: reason.to_string(),
            });
            self.disconnect(client);
        }
    }

    /// Bytes received on a client's control stream.
    pub fn handle_stream_bytes(&mut self, now: Duration, client: ClientId, bytes: &[u8]) {
        let mut frames = Vec::new();
        let mut failure = None;
        match self.sessions.get_mut(&client) {
            None => return,
            Some(session) => {
                session.last_heard = now;
                if let Err(overrun) = session.limits.stream(now, bytes.len()) {
                    self.counters.flood_kicks += 1;
                    self.kick(client, &overrun.to_string());
                    return;
                }
                session.decoder.push(bytes);
                loop {
                    match session.decoder.next_frame() {
                        Ok(Some(frame)) => frames.push(frame),
                        Ok(None) => break,
                        Err(e) => {
                            failure = Some(e);
                            break;
                        }
                    }
                }
            }
        }
        for frame in frames {
            match control::decode_client(&frame) {
                Ok(message) => self.handle_control(now, client, message),
                Err(e) => {
                    self.counters.control_malformed += 1;
                    self.kick(client, &format!("bad control message: {e}"));
                    return;
                }
            }
        }
        if let Some(e) = failure {
            self.counters.control_malformed += 1;
            self.kick(client, &format!("bad control stream: {e}"));
        }
    }

    /// One decoded control message.
    pub fn handle_control(&mut self, now: Duration, client: ClientId, message: ClientControl) {
        let Some(session) = self.sessions.get_mut(&client) else {
            return;
        };
        session.last_heard = now;
        match message {
            ClientControl::Hello {
                version,
                name,
                token,
            } => self.hello(client, version, name, token),
            ClientControl::Admin(command) => {
                if !self.sessions.get(&client).is_some_and(|s| s.admin) {
                    self.counters.admin_refused += 1;
                    self.kick(client, "admin commands need an admin token");
                    return;
                }
                match command {
                    AdminCommand::SetTickRate { hz } => {
                        if let Err(reason) = self.set_tick_rate(hz) {
                            self.send_control(client, &ServerControl::Kick { reason });
                        }
                    }
                    AdminCommand::Kick {
                        client: target,
                        reason,
                    } => self.kick(target, &reason),
                }
            }
            ClientControl::Ping { nonce } => {
                self.send_control(client, &ServerControl::Pong { nonce });
            }
            ClientControl::Bye => {
                self.outbox.push_back(Transmit::Close {
                    client,
                    reason: "client said bye".into(),
                });
                self.disconnect(client);
            }
        }
    }

    /// One datagram from a client: counted, checked against the
    /// connection's budgets, decoded (or counted malformed and dropped).
    pub fn handle_datagram(&mut self, now: Duration, client: ClientId, bytes: &[u8]) {
        self.counters.datagrams_received += 1;
        let tick = self.tick;
        let Some(session) = self.sessions.get_mut(&client) else {
            return;
        };
        session.last_heard = now;
        if let Err(overrun) = session.limits.datagram(now, bytes.len()) {
            self.counters.flood_kicks += 1;
            self.kick(client, &overrun.to_string());
            return;
        }
        if session.phase != Phase::Playing {
            self.counters.datagrams_unexpected += 1;
            return;
        }
        match datagram::decode_client(bytes) {
            Ok(ClientDatagram::Input {
                inputs,
                ack_snapshot_tick,
            }) => {
                session.ack_snapshot_tick =
                    session.ack_snapshot_tick.max(ack_snapshot_tick.min(tick));
                self.counters.inputs_invalid += session.receive_inputs(&inputs, tick);
            }
            Err(_) => {
                self.counters.datagrams_malformed += 1;
                if let Err(overrun) = session.limits.malformed(now) {
                    self.counters.garbage_kicks += 1;
                    self.kick(client, &overrun.to_string());
                }
            }
        }
    }

    /// An operator's tick rate: applied now and made the rate the adaptive
    /// tick rate returns to (and the floor lowered to it if needed), so that
    /// load adaptation does not undo the operator's choice.
    pub fn set_tick_rate(&mut self, hz: u32) -> Result<(), String> {
        self.change_tick_rate(hz)?;
        self.config.tick_hz = hz;
        self.config.min_tick_hz = self.config.min_tick_hz.min(hz);
        self.calm_windows = 0;
        Ok(())
    }

    /// Changes the tick rate through `World::set_dt` (velocities kept) and tells
    /// every client.
    fn change_tick_rate(&mut self, hz: u32) -> Result<(), String> {
        if !(1..=1000).contains(&hz) {
            return Err(format!("tick rate {hz} Hz is not in 1..=1000"));
        }
        if hz == self.tick_hz {
            return Ok(());
        }
        let dt = 1.0 / f64::from(hz);
        self.world.set_dt(dt).map_err(|e| e.to_string())?;
        self.tick_hz = hz;
        self.clock.set_rate(hz);
        self.counters.tick_rate_changes += 1;
        self.recent_tick_ms.clear();
        let message = ServerControl::TickRate {
            tick_hz: hz,
            dt,
            tick: self.tick,
        };
        let clients: Vec<ClientId> = self.sessions.keys().copied().collect();
        for client in clients {
            self.send_control(client, &message);
        }
        Ok(())
    }

    /// The next queued transmission.
    pub fn poll_transmit(&mut self) -> Option<Transmit> {
        self.outbox.pop_front()
    }

    /// When `tick` should next be called.
    pub fn next_deadline(&self) -> Option<Duration> {
        self.clock.next_due()
    }

    fn send_control(&mut self, client: ClientId, message: &ServerControl) {
        // Encoding our own message type cannot fail short of a 16 MiB scene.
        match control::encode_frame(message) {
            Ok(frame) => self.outbox.push_back(Transmit::Control { client, frame }),
            Err(e) => self.outbox.push_back(Transmit::Close {
                client,
                reason: format!("server could not encode a message: {e}"),
            }),
        }
    }
}
