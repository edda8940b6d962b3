//! The client's protocol state machine: `Hello`, `Welcome`, inputs out,
//! snapshots in; on top, time sync, interpolation and prediction, so that
//! [`ClientCore::view`] is what a renderer draws. No sockets, no clock: the
//! driver hands in bytes and `now`.
//!
//! - [`timesync`]: the server's clock, tick and the round-trip time;
//! - [`interpolation`]: the jitter buffer and remote bodies at `server time - delay`;
//! - [`prediction`]: the own avatar ahead of the server, rewind and replay;
//! - [`correction`]: the visible correction, smoothed;
//! - [`metrics`]: what a bot or load test reports.

pub mod correction;
pub mod interpolation;
pub mod metrics;
pub mod prediction;
pub mod replay_budget;
mod snapshots;
pub mod timesync;
mod update;

use std::collections::VecDeque;
use std::time::Duration;

use quiver_protocol::control::{self, ClientControl, ServerControl, Welcome};
use quiver_protocol::datagram::{self, ClientDatagram, INPUT_HISTORY, Input, ServerDatagram};
use quiver_protocol::framing::FrameDecoder;
use quiver_protocol::{MAX_CONTROL_FRAME, PROTOCOL_VERSION, ProtocolError};

pub use correction::{Correction, SmoothingConfig};
pub use interpolation::{Interpolator, RenderedBody, RenderedParticle, Sampled};
pub use metrics::ClientMetrics;
pub use prediction::{PredictionScope, Predictor, Reconciled};
pub use snapshots::{ReceivedSnapshot, SnapshotBuffer, SnapshotRefused};
pub use timesync::TimeSync;
pub use update::{Controls, View, snapshot_spacing};

/// Something for the driver to send.
#[derive(Clone, Debug, PartialEq)]
pub enum ClientTransmit {
    Control(Vec<u8>),
    Datagram(Vec<u8>),
    Close(String),
}

/// Something that happened, for the driver's user (polled with
/// [`ClientCore::poll_event`]). At most [`MAX_EVENTS`] wait; older ones are
/// dropped when nobody polls.
#[derive(Clone, Debug, PartialEq)]
pub enum ClientEvent {
    /// Joined: the `Welcome` is in [`ClientCore::welcome`].
    Welcome { client_id: u32, avatar: u32 },
    /// The server changed its tick rate.
    TickRate { tick_hz: u32, dt: f64, tick: u64 },
    /// The server's tick-time statistics.
    Stats {
        tick_ms_p50: f64,
        tick_ms_p99: f64,
        clients: u32,
    },
    /// A snapshot part arrived; `complete` once all of that tick's parts have.
    /// The state is in [`ClientCore::snapshots`].
    Snapshot { tick: u64, complete: bool },
    /// The session ended: kicked, told bye, left, or the transport is gone.
    Closed { reason: String },
}

/// Events kept for a driver that does not poll them.
pub const MAX_EVENTS: usize = 1024;

/// Where the session is.
#[derive(Clone, Debug, PartialEq)]
pub enum ClientPhase {
    /// `Hello` sent, waiting for `Welcome`.
    Joining,
    Playing,
    /// Kicked, told bye, or broken; the reason.
    Closed(String),
}

/// What the client has seen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ClientCounters {
    pub snapshot_datagrams: u64,
    pub snapshots_complete: u64,
    pub datagrams_malformed: u64,
    pub inputs_sent: u64,
    pub tick_rate_changes: u64,
}

/// How a client behaves beyond the protocol.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClientOptions {
    /// Predict the own avatar (`None`: show it interpolated like the rest).
    pub prediction: Option<PredictionScope>,
    pub smoothing: SmoothingConfig,
    /// How often the round-trip time is probed.
    pub ping_interval: Duration,
    /// Extra lead of inputs beyond half the round trip and the jitter (s).
    pub input_margin: f64,
    /// Simulated seconds of replay allowed per second (see
    /// [`replay_budget`]): a game client's default is generous; bots that
    /// share a core by the hundred use [`replay_budget::BOT_REPLAY_SPEED`].
    pub replay_speed: f64,
}

impl Default for ClientOptions {
    fn default() -> Self {
        Self {
            prediction: Some(PredictionScope::Scene),
            smoothing: SmoothingConfig::default(),
            ping_interval: Duration::from_millis(500),
            input_margin: 0.005,
            replay_speed: replay_budget::REPLAY_SPEED,
        }
    }
}

/// The client state machine.
#[derive(Debug)]
pub struct ClientCore {
    phase: ClientPhase,
    welcome: Option<Welcome>,
    tick_hz: u32,
    dt: f64,
    decoder: FrameDecoder,
    outbox: VecDeque<ClientTransmit>,
    snapshots: SnapshotBuffer,
    next_sequence: u32,
    history: VecDeque<Input>,
    counters: ClientCounters,
    /// The server's own tick time, from its stats messages (ms).
    pub server_tick_ms: Option<(f64, f64)>,
    last_heard: Duration,
    events: VecDeque<ClientEvent>,
    options: ClientOptions,
    sync: Option<TimeSync>,
    interpolator: Option<Interpolator>,
    predictor: Option<Predictor>,
    pings: VecDeque<(u64, Duration)>,
    next_ping: Duration,
    next_nonce: u64,
    last_update: Option<Duration>,
    metrics: ClientMetrics,
    /// The newest tick an input was sent for.
    input_tick: u64,
    /// Inputs sent, oldest first, for replay and late-input checks.
    sent: VecDeque<Input>,
    /// Input lead added after late inputs (s).
    late_extra: f64,
    /// Particles of the scene itself; the server's avatars come after them.
    scene_particles: Option<u32>,
    /// How far past its last predicted tick the avatar is shown (s).
    predicted_ahead: f64,
    /// The input lead in use (s).
    lead: Option<f64>,
    /// How many ticks reconciliations may still replay.
    replay_budget: replay_budget::ReplayBudget,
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
            decoder: FrameDecoder::new(MAX_CONTROL_FRAME),
            outbox: VecDeque::new(),
            snapshots: SnapshotBuffer::default(),
            next_sequence: 1,
            history: VecDeque::new(),
            counters: ClientCounters::default(),
            server_tick_ms: None,
            last_heard: now,
            events: VecDeque::new(),
            options,
            sync: None,
            interpolator: None,
            predictor: None,
            pings: VecDeque::new(),
            next_ping: now,
            next_nonce: 1,
            last_update: None,
            metrics: ClientMetrics::default(),
            input_tick: 0,
            sent: VecDeque::new(),
            late_extra: 0.0,
            scene_particles: None,
            predicted_ahead: 0.0,
            lead: None,
            replay_budget: replay_budget::ReplayBudget::default(),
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
        self.sync.as_ref()?.server_time(now)
    }

    pub fn options(&self) -> &ClientOptions {
        &self.options
    }

    pub fn snapshots(&self) -> &SnapshotBuffer {
        &self.snapshots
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
            ServerControl::Welcome(welcome) => {
                self.tick_hz = welcome.tick_hz;
                self.dt = welcome.dt;
                self.start_playing(&welcome);
                self.push_event(ClientEvent::Welcome {
                    client_id: welcome.client_id,
                    avatar: welcome.avatar,
                });
                self.welcome = Some(welcome);
                self.phase = ClientPhase::Playing;
            }
            ServerControl::TickRate { tick_hz, dt, tick } => {
                self.tick_hz = tick_hz;
                self.dt = dt;
                self.counters.tick_rate_changes += 1;
                if let Some(sync) = &mut self.sync {
                    sync.on_tick_rate(tick, dt);
                }
                if let Some(predictor) = &mut self.predictor {
                    predictor.set_dt(dt);
                }
                self.push_event(ClientEvent::TickRate { tick_hz, dt, tick });
            }
            ServerControl::Stats {
                tick_ms_p50,
                tick_ms_p99,
                clients,
            } => {
                self.server_tick_ms = Some((tick_ms_p50, tick_ms_p99));
                if tick_ms_p50.is_finite() && tick_ms_p99.is_finite() {
                    self.metrics.server_tick_ms_p50.record(tick_ms_p50);
                    self.metrics.server_tick_ms_p99_max =
                        self.metrics.server_tick_ms_p99_max.max(tick_ms_p99);
                }
                self.push_event(ClientEvent::Stats {
                    tick_ms_p50,
                    tick_ms_p99,
                    clients,
                });
            }
            ServerControl::Pong { nonce } => self.pong(now, nonce),
            ServerControl::Kick { reason } => self.close(format!("kicked: {reason}")),
            ServerControl::Bye { reason } => self.close(format!("server closed: {reason}")),
        }
    }

    /// One datagram from the server.
    pub fn handle_datagram(&mut self, now: Duration, bytes: &[u8]) {
        self.last_heard = now;
        self.metrics.bytes_down += bytes.len() as u64;
        match datagram::decode_server(bytes) {
            Ok(ServerDatagram::Snapshot { header, payload }) => {
                self.counters.snapshot_datagrams += 1;
                self.metrics.snapshot_bytes_down += bytes.len() as u64;
                let tick = header.tick;
                let time = header.time;
                let first_part = (header.part == 0).then_some(header.ack_input);
                let first_of_tick = self.snapshots.get(tick).is_none();
                let complete = self.snapshots.insert(now, header, &payload);
                if complete {
                    self.counters.snapshots_complete += 1;
                }
                if first_of_tick && self.snapshots.get(tick).is_some() {
                    self.on_new_snapshot(now, tick, time);
                }
                if let Some(ack) = first_part {
                    self.check_ack(tick, ack);
                }
                self.reconcile(now, tick);
                self.push_event(ClientEvent::Snapshot { tick, complete });
            }
            Err(_) => self.counters.datagrams_malformed += 1,
        }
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
        let sequence = self.next_sequence;
        self.next_sequence = self.next_sequence.wrapping_add(1).max(1);
        let input = Input {
            sequence,
            tick,
            movement,
            jump,
            grab,
        };
        self.history.push_front(input);
        self.remember_sent(input);
        self.history.truncate(INPUT_HISTORY);
        let bytes = datagram::encode_client(&ClientDatagram::Input {
            inputs: self.history.iter().copied().collect(),
            ack_snapshot_tick: self.snapshots.ack_tick(),
        })?;
        self.metrics.bytes_up += bytes.len() as u64;
        self.outbox.push_back(ClientTransmit::Datagram(bytes));
        self.counters.inputs_sent += 1;
        Ok(sequence)
    }

    /// Says `Bye` and closes.
    pub fn leave(&mut self) {
        self.send_control(&ClientControl::Bye);
        self.outbox.push_back(ClientTransmit::Close("bye".into()));
        self.close("left".into());
    }

    /// The transport connection is gone (closed by the server, lost, timed
    /// out); `reason` says how. Nothing to send any more.
    pub fn transport_closed(&mut self, reason: &str) {
        self.close(format!("connection closed: {reason}"));
    }

    /// The next event, oldest first.
    pub fn poll_event(&mut self) -> Option<ClientEvent> {
        self.events.pop_front()
    }

    fn push_event(&mut self, event: ClientEvent) {
        if self.events.len() >= MAX_EVENTS {
            self.events.pop_front();
        }
        self.events.push_back(event);
    }

    /// Enters `Closed` once: the first reason is kept and announced.
    fn close(&mut self, reason: String) {
        if matches!(self.phase, ClientPhase::Closed(_)) {
            return;
        }
        self.phase = ClientPhase::Closed(reason.clone());
        self.push_event(ClientEvent::Closed { reason });
    }

    /// Sends an admin command (the server honours it only with an admin token).
    pub fn admin(&mut self, command: control::AdminCommand) {
        self.send_control(&ClientControl::Admin(command));
    }

    pub fn poll_transmit(&mut self) -> Option<ClientTransmit> {
        self.outbox.pop_front()
    }

    fn send_control(&mut self, message: &ClientControl) {
        match control::encode_frame(message) {
            Ok(frame) => {
                self.metrics.bytes_up += frame.len() as u64;
                self.outbox.push_back(ClientTransmit::Control(frame));
            }
            Err(e) => self.fail(&format!("could not encode a control message: {e}")),
        }
    }

    fn fail(&mut self, reason: &str) {
        self.close(reason.to_string());
        self.outbox
            .push_back(ClientTransmit::Close(reason.to_string()));
    }
}
