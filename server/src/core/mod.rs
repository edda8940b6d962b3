//! The server's logic as a state machine with no I/O and no clock (the model is
//! quinn-proto): the driver hands in bytes and `now` and takes back what to send.
//!
//! - [`ServerCore::connect`] / [`ServerCore::disconnect`]: a transport connection opened / closed;
//! - [`ServerCore::handle_stream_bytes`]: bytes of the client's reliable control stream;
//! - [`ServerCore::handle_datagram`]: one unreliable datagram;
//! - [`ServerCore::tick`]: run the fixed steps that are due, send snapshots;
//! - [`ServerCore::poll_transmit`]: the next thing to send;
//! - [`ServerCore::next_deadline`]: when to call `tick` again.
//!
//! [`ServerCore`] is a dispatcher over parts that own their state and the
//! methods on it, so each piece of state is found with everything that
//! touches it:
//!
//! - [`Simulation`](simulation): the world, the avatar pool, the tick and its rate;
//! - [`Sessions`](sessions): every connection's [`Session`](session), by id;
//! - [`Admission`](admission): who may join (the admin token, the [`Authenticator`](auth));
//! - [`Snapshots`](snapshots): whose snapshot is due on which tick and who gets what
//!   ([`stagger`], [`snapshot`], [`selective`], [`priority`], [`interest`]);
//! - [`TickLoad`](load): what steps cost, and the adaptive tick rate;
//! - [`Outbox`](outbox): what waits for the driver; [`Counters`](counters): what happened;
//!   [`Events`](events): joins, refusals, kicks, leaves and rate changes, for the log.

mod admission;
pub mod auth;
mod avatars;
pub mod clock;
pub mod config;
mod counters;
mod error;
mod events;
mod interest;
pub mod limits;
mod load;
mod outbox;
mod persist;
mod priority;
mod selective;
mod session;
mod sessions;
mod simulation;
mod snapshot;
pub(crate) mod snapshots;
mod stagger;
mod states;
pub mod status;

use std::time::Duration;

use quiver_physics::World;
use quiver_protocol::MAX_CONTROL_FRAME;
use quiver_protocol::control::{self, AdminCommand, ClientControl, ServerControl};
use quiver_protocol::stats::Histogram;

use admission::{Admission, Hello, Refusal};
use events::Events;
use load::{Rates, TickLoad};
use outbox::Outbox;
use session::Received;
use sessions::Sessions;
use simulation::Simulation;
pub use simulation::SleepCounts;
use snapshots::Snapshots;
pub use snapshots::{LastSent, LatestSnapshot};

pub(crate) use admission::constant_time_eq;
pub use auth::{AuthError, Authenticator};
pub use avatars::AvatarPool;
pub use clock::TickClock;
pub use config::{AvatarConfig, ConfigError, ServerConfig};
pub use counters::Counters;
pub use error::ServerError;
pub use events::{RateCause, ServerEvent};
pub use limits::RateLimits;
pub use outbox::Transmit;
pub use persist::{ResumeError, STATE_FORMAT, SavedState, scene_digest};
pub use session::{ClientId, Phase, Session};
pub use snapshot::Tally;
pub use snapshot::capture as capture_snapshot;

/// The authoritative server.
#[derive(Debug)]
pub struct ServerCore {
    config: ServerConfig,
    sim: Simulation,
    sessions: Sessions,
    admission: Admission,
    snapshots: Snapshots,
    load: TickLoad,
    outbox: Outbox,
    counters: Counters,
    events: Events,
}

impl ServerCore {
    /// A server running `world` (built from `scene_source`), with room for
    /// `config.max_clients` avatars.
    pub fn new(
        config: ServerConfig,
        scene_source: String,
        world: World,
    ) -> Result<Self, ServerError> {
        config.validate()?;
        let interest_radius = config
            .interest_radius
            .unwrap_or_else(|| interest::scene_radius(&world, &config.avatar.spawn));
        let sim = Simulation::new(&config, scene_source, world)?;
        let bytes = sim.largest_welcome_bytes(&config)?;
        if bytes > MAX_CONTROL_FRAME {
            return Err(ServerError::SceneTooLarge {
                bytes,
                limit: MAX_CONTROL_FRAME,
            });
        }
        let snapshots = Snapshots::new(sim.world(), interest_radius);
        Ok(Self {
            config,
            sim,
            sessions: Sessions::default(),
            admission: Admission::default(),
            snapshots,
            load: TickLoad::default(),
            outbox: Outbox::default(),
            counters: Counters::default(),
            events: Events::default(),
        })
    }

    /// Sessions presenting this token in `Hello` may send admin commands (and
    /// need no connect token).
    pub fn set_admin_token(&mut self, token: Option<String>) {
        self.admission.set_admin_token(token);
    }

    /// With an authenticator, `Hello` needs a valid connect token.
    pub fn set_authenticator(&mut self, auth: Option<Authenticator>) {
        self.admission.set_authenticator(auth);
    }

    pub fn requires_token(&self) -> bool {
        self.admission.requires_token()
    }

    /// The wall-clock time (unix seconds) that tokens' expiry is judged by;
    /// the driver sets it before handing in stream bytes.
    pub fn set_unix_time(&mut self, unix_secs: u64) {
        self.admission.set_unix_time(unix_secs);
    }

    pub fn world(&self) -> &World {
        self.sim.world()
    }

    pub fn tick_count(&self) -> u64 {
        self.sim.tick()
    }

    pub fn tick_hz(&self) -> u32 {
        self.sim.tick_hz()
    }

    pub fn max_clients(&self) -> usize {
        self.config.max_clients
    }

    /// The most a client is sent a second (kbit/s; 0: no limit).
    pub fn client_kbps(&self) -> u32 {
        self.config.client_kbps
    }

    /// Particles awake and asleep after the last step.
    pub fn sleep_counts(&self) -> SleepCounts {
        self.sim.sleep_counts()
    }

    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// The interest radius in force (m; 0: every client looks at everything).
    pub fn interest_radius(&self) -> f64 {
        self.snapshots.interest_radius()
    }

    /// Tick cost in milliseconds over the whole run.
    pub fn tick_ms_total(&self) -> &Histogram {
        self.load.total_ms()
    }

    pub fn session(&self, client: ClientId) -> Option<&Session> {
        self.sessions.get(client)
    }

    pub fn players(&self) -> usize {
        self.sessions.players()
    }

    pub fn clients(&self) -> impl Iterator<Item = ClientId> + '_ {
        self.sessions.ids()
    }

    /// The newest snapshot capture, as sent to the players.
    pub fn latest_snapshot(&self) -> Option<LatestSnapshot<'_>> {
        self.snapshots.latest()
    }

    /// What the newest snapshot's per-client choices went through, summed
    /// over the clients: entities near, looked at, due and chosen.
    pub fn snapshot_tally(&self) -> Tally {
        self.snapshots.tally()
    }

    /// The avatar pool's particles (after the scene's own).
    pub fn avatar_particles(&self) -> &[quiver_physics::ParticleId] {
        self.sim.avatar_particles()
    }

    pub fn snapshot_hz(&self) -> u32 {
        self.config.snapshot_hz
    }

    /// What `client` was sent last: the tick and how many bodies and
    /// particles (everything, when snapshots are not chosen per client).
    pub fn last_sent(&self, client: ClientId) -> Option<LastSent> {
        let session = self.sessions.get(client)?;
        self.snapshots.last_sent(session, &self.config)
    }

    /// A transport connection opened; returns its id. `max_datagram` is the
    /// largest datagram the path takes (quinn's `max_datagram_size`).
    pub fn connect(&mut self, now: Duration, max_datagram: usize) -> ClientId {
        self.sessions.open(now, max_datagram, self.config.limits)
    }

    /// The path's datagram limit changed.
    pub fn set_max_datagram(&mut self, client: ClientId, max_datagram: usize) {
        if let Some(s) = self.sessions.get_mut(client) {
            s.max_datagram = max_datagram;
        }
    }

    /// The transport connection is gone (closed by either side, or lost),
    /// for `reason`.
    pub fn disconnect(&mut self, client: ClientId, reason: &str) {
        if let Some(session) = self.sessions.get(client)
            && session.phase == Phase::Playing
        {
            self.events.push(ServerEvent::Left {
                client,
                name: session.name.clone(),
                reason: reason.to_string(),
            });
        }
        self.forget(client);
    }

    /// Drops `client`'s session, its token's client id and its avatar.
    fn forget(&mut self, client: ClientId) {
        let Some(session) = self.sessions.remove(client) else {
            return;
        };
        self.admission.release(session.token_client_id, client);
        if let Some(avatar) = session.avatar {
            self.sim.release_avatar(avatar);
        }
        if session.phase == Phase::Playing {
            self.counters.leaves += 1;
        }
    }

    /// Sends `Kick { reason }` and closes.
    pub fn kick(&mut self, client: ClientId, reason: &str) {
        let Some(session) = self.sessions.get(client) else {
            return;
        };
        self.events.push(ServerEvent::Kicked {
            client,
            name: session.name.clone(),
            reason: reason.to_string(),
        });
        self.send_kick(client, reason);
    }

    /// Sends `Kick { reason }`, closes and forgets the session, silently.
    fn send_kick(&mut self, client: ClientId, reason: &str) {
        let kick = ServerControl::Kick {
            reason: reason.to_string(),
        };
        self.outbox.control(client, &kick);
        self.outbox.close(client, reason);
        self.forget(client);
    }

    /// Tells every client `Bye` and closes them all (shutdown).
    pub fn shutdown(&mut self, reason: &str) {
        let bye = ServerControl::Bye {
            reason: reason.to_string(),
        };
        let clients: Vec<ClientId> = self.sessions.ids().collect();
        for client in clients {
            self.outbox.control(client, &bye);
            self.outbox.close(client, reason);
            self.forget(client);
        }
    }

    /// Bytes received on a client's control stream.
    pub fn handle_stream_bytes(&mut self, now: Duration, client: ClientId, bytes: &[u8]) {
        let Some(session) = self.sessions.get_mut(client) else {
            return;
        };
        let received = match session.receive_stream(now, bytes) {
            Ok(received) => received,
            Err(overrun) => {
                self.counters.flood_kicks += 1;
                return self.kick(client, &overrun.to_string());
            }
        };
        for frame in received.frames {
            match control::decode_client(&frame) {
                Ok(message) => self.handle_control(now, client, message),
                Err(e) => {
                    self.counters.control_malformed += 1;
                    return self.kick(client, &format!("bad control message: {e}"));
                }
            }
        }
        if let Some(e) = received.broken {
            self.counters.control_malformed += 1;
            self.kick(client, &format!("bad control stream: {e}"));
        }
    }

    /// One decoded control message.
    pub fn handle_control(&mut self, now: Duration, client: ClientId, message: ClientControl) {
        let Some(session) = self.sessions.get_mut(client) else {
            return;
        };
        session.last_heard = now;
        match message {
            ClientControl::Hello {
                version,
                name,
                token,
            } => self.hello(
                client,
                Hello {
                    version,
                    name,
                    token,
                },
            ),
            ClientControl::Admin(command) => self.admin(client, command),
            ClientControl::Ping { nonce } => {
                self.outbox.control(client, &ServerControl::Pong { nonce });
            }
            ClientControl::Bye => {
                self.outbox.close(client, "client said bye");
                self.disconnect(client, "said bye");
            }
        }
    }

    /// Admits `client` (an avatar and the `Welcome`) or kicks it with the reason.
    fn hello(&mut self, client: ClientId, hello: Hello) {
        let name = hello.name.clone();
        let entry =
            match self
                .admission
                .admit(client, hello, &self.sessions, self.config.max_clients)
            {
                Ok(entry) => entry,
                Err(refusal) => return self.refuse(client, &name, &refusal),
            };
        if let Some(session) = self.sessions.get_mut(client) {
            // Set now so that every way out below releases the client id.
            session.token_client_id = entry.token_client_id;
        }
        let Some(avatar) = self.sim.claim_avatar(&self.config.avatar) else {
            return self.refuse(client, &name, &Refusal::NoAvatar);
        };
        if let Some(session) = self.sessions.get_mut(client) {
            self.events.push(ServerEvent::Joined {
                client,
                name: entry.name.clone(),
                admin: entry.admin,
            });
            session.join(entry, avatar);
        }
        self.counters.joins += 1;
        let welcome = self.sim.welcome(client, avatar, &self.config);
        self.outbox
            .control(client, &ServerControl::Welcome(welcome));
    }

    fn refuse(&mut self, client: ClientId, name: &str, refusal: &Refusal) {
        refusal.count(&mut self.counters);
        let reason = refusal.to_string();
        self.events.push(ServerEvent::Refused {
            client,
            name: name.to_string(),
            reason: reason.clone(),
        });
        self.send_kick(client, &reason);
    }

    /// An admin command, honoured only from a session with the admin token.
    fn admin(&mut self, client: ClientId, command: AdminCommand) {
        if !self.sessions.get(client).is_some_and(|s| s.admin) {
            self.counters.admin_refused += 1;
            return self.kick(client, "admin commands need an admin token");
        }
        let reply = match command {
            AdminCommand::SetTickRate { hz } => self
                .set_tick_rate(hz)
                .map(|()| format!("ok: tick rate {hz} Hz")),
            AdminCommand::Kick {
                client: target,
                reason,
            } => {
                if self.sessions.contains(target) {
                    self.kick(target, &reason);
                    Ok(format!("ok: kicked {target}"))
                } else {
                    Err(format!("kick: no client {target}"))
                }
            }
            AdminCommand::Players => Ok(status::player_lines(self)),
            AdminCommand::Status => Ok(status::status_line(self, &[])),
        };
        let (ok, text) = match reply {
            Ok(text) => (true, text),
            Err(text) => (false, text),
        };
        if self.sessions.contains(client) {
            self.outbox
                .control(client, &ServerControl::AdminReply { ok, text });
        }
    }

    /// One datagram from a client: counted, checked against the
    /// connection's budgets, decoded (or counted malformed and dropped).
    pub fn handle_datagram(&mut self, now: Duration, client: ClientId, bytes: &[u8]) {
        self.counters.datagrams_received += 1;
        let tick = self.sim.tick();
        let Some(session) = self.sessions.get_mut(client) else {
            return;
        };
        let c = &mut self.counters;
        match session.receive_datagram(now, bytes, tick) {
            Received::Inputs { invalid } => c.inputs_invalid += invalid,
            Received::Unexpected => c.datagrams_unexpected += 1,
            Received::Flood(overrun) => {
                c.flood_kicks += 1;
                self.kick(client, &overrun.to_string());
            }
            Received::Malformed(None) => c.datagrams_malformed += 1,
            Received::Malformed(Some(overrun)) => {
                c.datagrams_malformed += 1;
                c.garbage_kicks += 1;
                self.kick(client, &overrun.to_string());
            }
        }
    }

    /// An operator's tick rate: applied now and made the rate the adaptive
    /// tick rate returns to (and the floor lowered to it if needed), so that
    /// load adaptation does not undo the operator's choice.
    pub fn set_tick_rate(&mut self, hz: u32) -> Result<(), String> {
        self.change_tick_rate(hz, RateCause::Operator)?;
        self.config.tick_hz = hz;
        self.config.min_tick_hz = self.config.min_tick_hz.min(hz);
        self.load.rate_chosen();
        Ok(())
    }

    /// Changes the tick rate (velocities kept) and tells every client.
    fn change_tick_rate(&mut self, hz: u32, cause: RateCause) -> Result<(), String> {
        let from_hz = self.sim.tick_hz();
        let Some(dt) = self.sim.set_rate(hz)? else {
            return Ok(());
        };
        self.events.push(ServerEvent::TickRate {
            from_hz,
            to_hz: hz,
            cause,
        });
        self.counters.tick_rate_changes += 1;
        self.load.rate_changed();
        let message = ServerControl::TickRate {
            tick_hz: hz,
            dt,
            tick: self.sim.tick(),
        };
        for client in self.sessions.ids() {
            self.outbox.control(client, &message);
        }
        Ok(())
    }

    /// Runs the steps due at `now` and queues what they produce. Returns the
    /// number of steps run (the driver times the call and reports it with
    /// [`ServerCore::record_tick_time`]).
    pub fn tick(&mut self, now: Duration) -> u32 {
        self.tick_at_most(now, u32::MAX)
    }

    /// [`tick`](Self::tick), stepping at most `max_steps` (and at most
    /// `max_catch_up`) now: the driver's bound on how long one call may hold
    /// it up. Steps beyond are dropped, as when over `max_catch_up`.
    pub fn tick_at_most(&mut self, now: Duration, max_steps: u32) -> u32 {
        self.expire_idle(now);
        self.expire_unwelcomed(now);
        self.sessions.note_quiet(now, snapshots::QUIET_AFTER);
        let most = self.config.max_catch_up.min(max_steps).max(1);
        let steps = self.sim.steps_due(now, most);
        for _ in 0..steps {
            self.step_once();
        }
        if self.load.stats_due(now, self.config.stats_interval) {
            self.send_stats();
        }
        steps
    }

    /// Runs exactly one step now, regardless of time (tests and benchmarks),
    /// and sends the snapshots of the clients whose turn it is.
    pub fn step_once(&mut self) {
        let spec = &self.config.avatar.spec;
        self.counters.inputs_applied += self.sim.step(self.sessions.playing_mut(), spec);
        self.counters.ticks += 1;
        let sent = self.snapshots.after_step(
            self.sim.world(),
            self.sim.tick(),
            self.sim.tick_hz(),
            &mut self.sessions,
            &self.config,
            &mut self.outbox,
        );
        self.counters.snapshot_datagrams += sent.datagrams;
        self.counters.snapshots_unencodable += sent.unencodable;
    }

    /// Drops sessions not heard from within `idle_timeout`.
    fn expire_idle(&mut self, now: Duration) {
        let timeout = self.config.idle_timeout;
        for client in self.sessions.silent(now, timeout) {
            self.counters.timeouts += 1;
            let reason = format!("no traffic for {} s", timeout.as_secs_f64());
            self.kick(client, &reason);
        }
    }

    /// Closes connections still without a `Welcome` `hello_timeout` after
    /// they opened (the driver opens them at their first packet, so the
    /// handshake's time counts too).
    fn expire_unwelcomed(&mut self, now: Duration) {
        let timeout = self.config.hello_timeout;
        for client in self.sessions.unwelcomed(now, timeout) {
            self.counters.hello_timeouts += 1;
            let reason = format!("not welcomed within {} s", timeout.as_secs_f64());
            self.kick(client, &reason);
        }
    }

    /// Whether a tick at `now` sends the stats message, which carries the
    /// process's CPU time ([`Self::set_process_cpu`]).
    pub fn stats_due(&self, now: Duration) -> bool {
        self.load.stats_due_at(now, self.config.stats_interval)
    }

    /// The process's CPU time so far (s), which the driver reads before a
    /// tick that [sends stats](Self::stats_due) (the core has no clock of
    /// its own): it goes in the next stats message.
    pub fn set_process_cpu(&mut self, seconds: Option<f64>) {
        self.load.process_cpu_s = seconds;
    }

    /// This period's step cost to every player, with the snapshot
    /// datagrams queued for each so far.
    fn send_stats(&mut self) {
        let (tick_ms_p50, tick_ms_p99) = self.load.take_period();
        let clients = self.sessions.players() as u32;
        for session in self.sessions.playing() {
            let message = ServerControl::Stats {
                tick_ms_p50,
                tick_ms_p99,
                clients,
                process_cpu_s: self.load.process_cpu_s,
                snapshot_datagrams: session.snapshot_datagrams,
            };
            self.outbox.control(session.id, &message);
        }
    }

    /// Reports how long the last `tick` call took for the steps it ran; with
    /// `adaptive_tick_rate`, the rate follows the load ([`load`]).
    pub fn record_tick_time(&mut self, elapsed: Duration, steps: u32) {
        let rates = Rates {
            adaptive: self.config.adaptive_tick_rate,
            configured: self.config.tick_hz,
            floor: self.config.min_tick_hz,
            current: self.sim.tick_hz(),
        };
        if let Some(hz) = self.load.record(elapsed, steps, rates) {
            // A refused rate leaves the current one.
            let _ = self.change_tick_rate(hz, RateCause::Adaptive);
        }
    }

    /// The world as it is now, for the state file.
    pub fn save_state(&self) -> SavedState {
        self.sim.save_state()
    }

    /// Goes on from `saved` (before any client joined): the tick rate, the
    /// tick, the world's clock and every scene particle's motion, exactly.
    /// The configured rate stays this start's: when the saved rate is lower
    /// (an operator's or the adaptive rate's choice), the adaptive tick rate
    /// raises it back once ticks are calm.
    pub fn resume(&mut self, saved: &SavedState) -> Result<(), ResumeError> {
        saved.check(self.sim.scene_source(), self.sim.scene_particles())?;
        // The previous positions were taken at the saved rate's `dt`: set it
        // first, then put them back untouched.
        self.change_tick_rate(saved.tick_hz, RateCause::Resume)
            .map_err(|_| ResumeError::TickRate(saved.tick_hz))?;
        self.sim.restore(saved)?;
        self.snapshots.resume();
        Ok(())
    }

    /// The next queued transmission.
    pub fn poll_transmit(&mut self) -> Option<Transmit> {
        self.outbox.pop()
    }

    /// The next thing that happened, for the log.
    pub fn poll_event(&mut self) -> Option<ServerEvent> {
        self.events.pop()
    }

    /// When `tick` should next be called.
    pub fn next_deadline(&self) -> Option<Duration> {
        self.sim.next_due()
    }
}
