//! The client's protocol state machine: `Hello`, `Welcome`, inputs out,
//! snapshots in; on top, time sync, interpolation and prediction, so that
//! [`ClientCore::view`] is what a renderer draws. No sockets, no clock: the
//! driver hands in bytes and `now`.
//!
//! [`ClientCore`] dispatches to parts that own their state:
//!
//! - [`pings`]: round-trip probes;
//! - [`lead`]: the inputs sent and how far ahead of the server they go;
//! - [`welcome`]: what a `Welcome` starts (the server's scene built once);
//! - [`timesync`]: the server's clock, tick and the round-trip time;
//! - [`remote`]: the world as received, [`snapshots`] in the jitter buffer
//!   and remote bodies [`interpolation`]-ed at `server time - delay`;
//! - [`own_avatar`]: the own avatar predicted ([`prediction`], rewind and
//!   replay, within a [`replay_budget`]), shown with a smoothed [`correction`];
//! - [`update`]: what a frame takes and gives; [`outbox`]: what waits for
//!   the driver; [`metrics`]: what a bot or load test reports; [`session`]:
//!   the phase, options and counters; [`keyed`]: a snapshot's entities as
//!   flat arrays.

pub mod correction;
pub mod interpolation;
pub mod keyed;
mod lead;
pub mod metrics;
mod outbox;
mod own_avatar;
mod pings;
pub mod prediction;
mod remote;
pub mod replay_budget;
mod session;
mod snapshots;
pub mod timesync;
mod update;
mod welcome;

use std::time::Duration;

use quiver_physics::DVec3;
use quiver_protocol::control::{self, ClientControl, ServerControl, Welcome};
use quiver_protocol::datagram::{self, ServerDatagram};
use quiver_protocol::framing::FrameDecoder;
use quiver_protocol::{MAX_CONTROL_FRAME, PROTOCOL_VERSION, ProtocolError};

use lead::InputLead;
pub use lead::InputRate;
use outbox::Outbox;
use own_avatar::OwnAvatar;
use pings::Pings;
use remote::Remote;

pub use correction::{Correction, SmoothingConfig};
pub use interpolation::{Interpolator, RenderedBody, RenderedParticle, Sampled};
pub use metrics::{ClientMetrics, Delivery, ServerCpu};
pub use outbox::{ClientEvent, ClientTransmit, MAX_EVENTS};
pub use prediction::{PredictionScope, Predictor, Reconciled};
pub use session::{ClientCounters, ClientOptions, ClientPhase};
pub use snapshots::{ReceivedSnapshot, SnapshotBuffer, SnapshotRefused};
pub use timesync::TimeSync;
pub use update::{Controls, View, snapshot_spacing};

/// The client state machine.
#[derive(Debug)]
pub struct ClientCore {
    phase: ClientPhase,
    welcome: Option<Welcome>,
    tick_hz: u32,
    dt: f64,
    options: ClientOptions,
    decoder: FrameDecoder,
    outbox: Outbox,
    counters: ClientCounters,
    metrics: ClientMetrics,
    last_heard: Duration,
    last_update: Option<Duration>,
    pings: Pings,
    inputs: InputLead,
    remote: Remote,
    /// Once playing, with prediction on and the scene built here: the own
    /// avatar predicted.
    own: Option<OwnAvatar>,
    /// Particles of the scene itself; the server's avatars come after them.
    scene_particles: Option<u32>,
}

impl ClientCore {
    /// A client that says `Hello` as `name` (with `token` if the server wants
    /// one), with the default options (prediction of the whole scene on).
    pub fn new(now: Duration, name: &str, token: Option<String>) -> Self {
        Self::with_options(now, name, token, ClientOptions::default())
    }

    pub fn with_options(
        now: Duration,
        name: &str,
        token: Option<String>,
        options: ClientOptions,
    ) -> Self {
        let mut client = Self {
            phase: ClientPhase::Joining,
            welcome: None,
            tick_hz: 0,
            dt: 0.0,
            options,
            decoder: FrameDecoder::new(MAX_CONTROL_FRAME),
            outbox: Outbox::default(),
            counters: ClientCounters::default(),
            metrics: ClientMetrics::default(),
            last_heard: now,
            last_update: None,
            pings: Pings::new(now),
            inputs: InputLead::default(),
            remote: Remote::default(),
            own: None,
            scene_particles: None,
        };
        client.send_control(&ClientControl::Hello {
            version: PROTOCOL_VERSION,
            name: name.to_string(),
            token,
        });
        client
    }

    pub fn phase(&self) -> &ClientPhase {
        &self.phase
    }

    pub fn welcome(&self) -> Option<&Welcome> {
        self.welcome.as_ref()
    }

    pub fn tick_hz(&self) -> u32 {
        self.tick_hz
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    pub fn counters(&self) -> ClientCounters {
        self.counters
    }

    pub fn metrics(&self) -> &ClientMetrics {
        &self.metrics
    }

    /// The server's time now, as this client estimates it (once synced).
    pub fn server_time(&self, now: Duration) -> Option<f64> {
        self.remote.sync.as_ref()?.server_time(now)
    }

    pub fn options(&self) -> &ClientOptions {
        &self.options
    }

    pub fn snapshots(&self) -> &SnapshotBuffer {
        &self.remote.snapshots
    }

    pub fn last_heard(&self) -> Duration {
        self.last_heard
    }

    /// Bytes received on the control stream.
    pub fn handle_stream_bytes(&mut self, now: Duration, bytes: &[u8]) {
        self.last_heard = now;
        self.metrics.bytes_down += bytes.len() as u64;
        self.decoder.push(bytes);
        loop {
            match self.decoder.next_frame() {
                Ok(Some(frame)) => match control::decode_server(&frame) {
                    Ok(message) => self.handle_control(now, message),
                    Err(e) => {
                        return self.fail(&format!("bad control message from the server: {e}"));
                    }
                },
                Ok(None) => return,
                Err(e) => return self.fail(&format!("bad control stream from the server: {e}")),
            }
        }
    }

    fn handle_control(&mut self, now: Duration, message: ServerControl) {
        match message {
            ServerControl::Welcome(welcome) => self.start_playing(welcome),
            ServerControl::TickRate { tick_hz, dt, tick } => {
                self.tick_hz = tick_hz;
                self.dt = dt;
                self.counters.tick_rate_changes += 1;
                self.remote.on_tick_rate(tick, dt);
                if let Some(own) = &mut self.own {
                    own.set_dt(dt);
                }
                self.outbox
                    .event(ClientEvent::TickRate { tick_hz, dt, tick });
            }
            ServerControl::Stats {
                tick_ms_p50,
                tick_ms_p99,
                clients,
                process_cpu_s,
                snapshot_datagrams,
            } => {
                self.metrics
                    .on_stats(now, tick_ms_p50, tick_ms_p99, clients, process_cpu_s);
                self.metrics
                    .delivery
                    .on_stats(snapshot_datagrams, self.counters.snapshot_datagrams);
                self.outbox.event(ClientEvent::Stats {
                    tick_ms_p50,
                    tick_ms_p99,
                    clients,
                });
            }
            ServerControl::Pong { nonce } => {
                if let Some(rtt) = self.pings.answer(now, nonce) {
                    self.metrics.rtt_ms.record(rtt.as_secs_f64() * 1e3);
                    self.remote.on_rtt(now, rtt);
                }
            }
            ServerControl::AdminReply { ok, text } => {
                self.outbox.event(ClientEvent::AdminReply { ok, text });
            }
            ServerControl::Kick { reason } => self.close(format!("kicked: {reason}")),
            ServerControl::Bye { reason } => self.close(format!("server closed: {reason}")),
        }
    }

    /// Joined: the clock, the jitter buffer and the prediction start from
    /// `welcome` ([`welcome::start`]).
    fn start_playing(&mut self, welcome: Welcome) {
        self.tick_hz = welcome.tick_hz;
        self.dt = welcome.dt;
        let started = welcome::start(&welcome, self.options.prediction, self.options.smoothing);
        self.remote.sync = Some(started.sync);
        self.remote.interpolator = Some(started.interpolator);
        self.metrics.playing_since = Some(self.last_heard);
        self.inputs.start(welcome.tick);
        self.scene_particles = started.scene_particles;
        match started.own {
            Some(Ok(own)) => self.own = Some(own),
            Some(Err(e)) => {
                tracing::warn!("prediction off: {e}");
                self.metrics.prediction_unavailable = Some(e.to_string());
            }
            None => {}
        }
        self.outbox.event(ClientEvent::Welcome {
            client_id: welcome.client_id,
            avatar: welcome.avatar,
        });
        self.welcome = Some(welcome);
        self.phase = ClientPhase::Playing;
    }

    /// One datagram from the server: a snapshot part into the buffer; a new
    /// tick's first part moves the clock and the jitter buffer, part 0 says
    /// which input the server applied, and the prediction reconciles.
    pub fn handle_datagram(&mut self, now: Duration, bytes: &[u8]) {
        self.last_heard = now;
        self.metrics.bytes_down += bytes.len() as u64;
        let Ok(ServerDatagram::Snapshot { header, payload }) = datagram::decode_server(bytes)
        else {
            self.counters.datagrams_malformed += 1;
            return;
        };
        self.counters.snapshot_datagrams += 1;
        self.metrics.snapshot_bytes_down += bytes.len() as u64;
        let tick = header.tick;
        let first_part = (header.part == 0).then_some(header.ack_input);
        let (complete, new_snapshot) = self.remote.receive(now, header, &payload);
        if complete {
            self.counters.snapshots_complete += 1;
        }
        if let Some(time) = new_snapshot {
            self.metrics.on_new_snapshot(now, time);
        }
        if let Some(ack) = first_part
            && self.inputs.check_ack(tick, ack)
        {
            self.metrics.inputs_late += 1;
        }
        if let (Some(own), Some(snapshot)) = (&mut self.own, self.remote.snapshots.get(tick)) {
            own.reconcile(now, snapshot, self.options.replay_speed, &mut self.metrics);
        }
        self.outbox.event(ClientEvent::Snapshot { tick, complete });
    }

    /// Queues this tick's input (the newest first, with the last few again).
    /// Returns its sequence number.
    pub fn send_input(
        &mut self,
        tick: u64,
        movement: [f32; 3],
        jump: bool,
        grab: bool,
    ) -> Result<u32, ProtocolError> {
        let input = self.inputs.file(tick, movement, jump, grab);
        self.counters.inputs_sent += 1;
        let bytes = self.inputs.datagram(self.remote.snapshots.ack_tick())?;
        self.queue_inputs(bytes);
        Ok(input.sequence)
    }

    /// One input datagram out.
    fn queue_inputs(&mut self, bytes: Vec<u8>) {
        self.metrics.bytes_up += bytes.len() as u64;
        self.outbox.send(ClientTransmit::Datagram(bytes));
        self.counters.input_datagrams += 1;
    }

    /// How often [`ClientCore::update`] need run: every tick, or every
    /// input datagram's worth of ticks at [`InputRate::Snapshot`] (a bot
    /// wakes half as often). `None` before the `Welcome`.
    pub fn update_interval(&self) -> Option<Duration> {
        (self.dt > 0.0).then(|| Duration::from_secs_f64(self.dt * self.ticks_per_datagram() as f64))
    }

    /// Server ticks one input datagram covers ([`InputRate`]).
    fn ticks_per_datagram(&self) -> u64 {
        let snapshot_hz = self.welcome.as_ref().map_or(0, |w| w.snapshot_hz);
        self.options
            .input_rate
            .ticks_per_datagram(snapshot_hz, self.dt)
    }

    /// Sends the inputs due up to `target` ([`InputLead::file_due`]).
    fn send_due_inputs(&mut self, target: u64, controls: Controls) {
        let per_datagram = self.ticks_per_datagram();
        let ack = self.remote.snapshots.ack_tick();
        match self.inputs.file_due(target, per_datagram, controls, ack) {
            Ok((filed, datagrams)) => {
                self.counters.inputs_sent += filed;
                for bytes in datagrams {
                    self.queue_inputs(bytes);
                }
            }
            // At most the history's inputs always encode; were they not to,
            // the next datagram repeats them.
            Err(e) => tracing::warn!("an input datagram did not encode: {e}"),
        }
    }

    /// The frame's work at `now`: probe the round trip when due, send the
    /// inputs of every server tick that became due (with `controls`) and
    /// predict them. Call it at least at the tick rate.
    pub fn update(&mut self, now: Duration, controls: Controls) {
        let elapsed = self
            .last_update
            .map_or(0.0, |t| now.saturating_sub(t).as_secs_f64());
        self.last_update = Some(now);
        if matches!(self.phase, ClientPhase::Closed(_)) {
            return;
        }
        if let Some(nonce) = self.pings.due(now, self.options.ping_interval) {
            self.send_control(&ClientControl::Ping { nonce });
        }
        if self.phase != ClientPhase::Playing {
            return;
        }
        if let Some(own) = &mut self.own {
            own.advance_correction(elapsed);
        }
        let Some(sync) = &self.remote.sync else {
            return;
        };
        let jitter = sync.jitter(interpolation::JITTER_QUANTILE);
        if let Some(interpolator) = &mut self.remote.interpolator {
            interpolator.adapt(now, jitter);
        }
        // At the snapshot rate an input's next copy goes a datagram interval
        // later, not a tick: the lead covers the difference, so that one lost
        // datagram is no likelier to make an input late than at the tick rate.
        let spacing = self.ticks_per_datagram().saturating_sub(1) as f64 * self.dt;
        let margin = self.options.input_margin + spacing;
        let Some(target) = self.inputs.aim(sync, now, jitter, margin, elapsed) else {
            return;
        };
        self.send_due_inputs(target, controls);
        if let Some(own) = &mut self.own {
            own.step_to(target, controls, elapsed, &self.inputs);
        }
    }

    /// Says `Bye` and closes.
    pub fn leave(&mut self) {
        self.send_control(&ClientControl::Bye);
        self.outbox.send(ClientTransmit::Close("bye".into()));
        self.close("left".into());
    }

    /// The transport connection is gone (closed by the server, lost, timed
    /// out); `reason` says how. Nothing to send any more.
    pub fn transport_closed(&mut self, reason: &str) {
        self.close(format!("connection closed: {reason}"));
    }

    /// The next event, oldest first.
    pub fn poll_event(&mut self) -> Option<ClientEvent> {
        self.outbox.next_event()
    }

    /// Sends an admin command (the server honours it only with an admin token).
    pub fn admin(&mut self, command: control::AdminCommand) {
        self.send_control(&ClientControl::Admin(command));
    }

    pub fn poll_transmit(&mut self) -> Option<ClientTransmit> {
        self.outbox.next_transmit()
    }

    /// How far ahead of the newest snapshot inputs are sent and the avatar
    /// predicted (s): a round trip, the jitter and a margin.
    pub fn input_lead(&self) -> Option<f64> {
        self.inputs.lead()
    }

    /// The server time remote state is shown at, for local time `now`.
    pub fn render_time(&self, now: Duration) -> Option<f64> {
        self.remote.render_time(now)
    }

    /// The interpolation delay (s), once playing.
    pub fn interpolation_delay(&self) -> Option<f64> {
        self.remote.delay()
    }

    pub fn time_sync(&self) -> Option<&TimeSync> {
        self.remote.sync.as_ref()
    }

    pub fn predictor(&self) -> Option<&Predictor> {
        self.own.as_ref().map(OwnAvatar::predictor)
    }

    /// The server's particle index of this player's avatar.
    pub fn avatar_index(&self) -> Option<u32> {
        self.welcome.as_ref().map(|w| w.avatar)
    }

    /// The own avatar as shown at `now`: predicted when prediction runs,
    /// else interpolated like everything else.
    pub fn avatar_view(&self, now: Duration) -> Option<RenderedParticle> {
        let index = self.avatar_index()?;
        if let Some(shown) = self
            .own
            .as_ref()
            .and_then(|own| own.shown(index, &self.inputs))
        {
            return Some(shown);
        }
        self.remote.particle_at(now, index)
    }

    /// Free particle `index` (not the own avatar) as shown at `now`.
    pub fn particle_view(&self, now: Duration, index: u32) -> Option<RenderedParticle> {
        self.remote.particle_at(now, index)
    }

    /// Rigid body `id` as shown at `now`.
    pub fn body_view(&self, now: Duration, id: u32) -> Option<RenderedBody> {
        self.remote.body_at(now, id)
    }

    /// Everything as shown at `now`.
    pub fn view(&self, now: Duration) -> View {
        self.remote
            .view(now, self.avatar_index(), self.avatar_view(now))
    }

    /// Positions of the other players' avatars in the newest snapshot
    /// (particles past the scene's own).
    pub fn other_avatars(&self) -> Vec<(u32, DVec3)> {
        match (self.welcome.as_ref(), self.scene_particles) {
            (Some(welcome), Some(first_avatar)) => self
                .remote
                .snapshots
                .avatars_except(first_avatar, welcome.avatar),
            _ => Vec::new(),
        }
    }

    /// Enters `Closed` once: the first reason is kept and announced.
    fn close(&mut self, reason: String) {
        if matches!(self.phase, ClientPhase::Closed(_)) {
            return;
        }
        self.phase = ClientPhase::Closed(reason.clone());
        self.outbox.event(ClientEvent::Closed { reason });
    }

    fn send_control(&mut self, message: &ClientControl) {
        match control::encode_frame(message) {
            Ok(frame) => {
                self.metrics.bytes_up += frame.len() as u64;
                self.outbox.send(ClientTransmit::Control(frame));
            }
            Err(e) => self.fail(&format!("could not encode a control message: {e}")),
        }
    }

    fn fail(&mut self, reason: &str) {
        self.close(reason.to_string());
        self.outbox.send(ClientTransmit::Close(reason.to_string()));
    }
}
