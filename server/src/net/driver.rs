//! [`Server`]: the task that owns the [`ServerCore`]. One `select!` takes, in
//! order of priority, the shutdown signal, the tick timer (`next_deadline`),
//! operator commands and connection events; after each, everything the core
//! queued is routed to its connection. Time is `Instant::now() - start`.
//! After each tick the driver publishes the core's state ([`Telemetry`]) for
//! the HTTP endpoint, which never touches the core itself.

use std::collections::HashMap;
use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use bytes::Bytes;
use quinn::SendDatagramError;
use quiver_protocol::fingerprint::Fingerprint;
use tokio::sync::mpsc;
use tokio::task::JoinHandle;
use tokio::time::Instant;

use super::backlog::{self, Backlog};
use super::commands::{OperatorCommand, OperatorRequest, USAGE};
use super::connection::{self, ConnEvent, ConnHandle, ConnId, FLUSH_TIMEOUT, Outgoing};
use super::error::NetError;
use super::gate::{Gate, GateLimits, Verdict};
use super::log;
use super::spectators::{Feed, Publisher};
use super::telemetry::{SentCounts, Telemetry};
use super::tls::{self, Identity};
use crate::core::{ClientId, Phase, SavedState, ServerCore, Transmit, status};

/// Connection events waiting for the driver; connection tasks wait when full.
const EVENT_QUEUE: usize = 4096;

/// The longest one wake-up of the tick may step for while catching up: well
/// within the second in which operator commands and health checks are
/// answered, however slow the world.
const WAKE_BUDGET: Duration = Duration::from_millis(250);

/// What a run did, for the log at exit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunSummary {
    pub ticks: u64,
    pub joins: u64,
    pub snapshot_datagrams: u64,
    pub tick_ms_p50: f64,
    pub tick_ms_p99: f64,
}

/// Writes a saved world away, on a blocking thread: what `--state-file`
/// plugs in, so that the driver knows nothing of files.
pub type SaveState = Arc<dyn Fn(&SavedState) + Send + Sync>;

/// How often to save, and how.
struct Saving {
    every: Duration,
    save: SaveState,
}

impl std::fmt::Debug for Saving {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Saving")
            .field("every", &self.every)
            .finish_non_exhaustive()
    }
}

struct Peer {
    conn: ConnId,
    handle: ConnHandle,
    max_datagram: usize,
    backlog: Backlog,
}

/// A bound server, ready to [`run`](Server::run).
#[derive(Debug)]
pub struct Server {
    endpoint: quinn::Endpoint,
    core: ServerCore,
    fingerprint: Fingerprint,
    /// Who gets a handshake (Retry, per-source and setup limits).
    gate: Gate,
    /// Saving the world (`--state-file`).
    saving: Option<Saving>,
    /// The spectator feed (`/live`), if the viewer is served.
    feed: Option<Feed>,
    telemetry: Telemetry,
}

/// The QUIC transport settings of every server connection: one
/// bidirectional stream (the control stream), no unidirectional ones, a
/// 15 s idle timeout, and a datagram queue of
/// [`backlog::datagram_queue_bytes`].
pub fn server_transport(client_kbps: u32) -> quinn::TransportConfig {
    let mut transport = quinn::TransportConfig::default();
    transport.max_concurrent_bidi_streams(1u32.into());
    transport.max_concurrent_uni_streams(0u32.into());
    transport.max_idle_timeout(Some(quinn::IdleTimeout::from(quinn::VarInt::from_u32(
        15_000,
    ))));
    if let Some(bytes) = backlog::datagram_queue_bytes(client_kbps) {
        transport.datagram_send_buffer_size(bytes);
    }
    transport
}

impl Server {
    /// Listens on `addr` (port 0: any free port). Must be called inside a
    /// tokio runtime.
    pub fn bind(addr: SocketAddr, core: ServerCore, identity: &Identity) -> Result<Self, NetError> {
        let config = tls::server_config(identity, server_transport(core.client_kbps()))?;
        let endpoint = udp_socket(addr)
            .and_then(|socket| {
                quinn::Endpoint::new(
                    quinn::EndpointConfig::default(),
                    Some(config),
                    socket,
                    std::sync::Arc::new(quinn::TokioRuntime),
                )
            })
            .map_err(|source| NetError::Bind { addr, source })?;
        let telemetry = Telemetry::new(core.max_clients());
        Ok(Self {
            endpoint,
            core,
            fingerprint: identity.fingerprint(),
            gate: Gate::new(GateLimits::default()),
            saving: None,
            feed: None,
            telemetry,
        })
    }

    /// Replaces the default [`GateLimits`].
    pub fn set_gate_limits(&mut self, limits: GateLimits) {
        self.gate = Gate::new(limits);
    }

    /// Saves the world with `save` every `every` and when stopping.
    pub fn save_state_every(&mut self, every: Duration, save: SaveState) {
        self.saving = Some(Saving { every, save });
    }

    /// Publishes every snapshot capture and the overlay's numbers to `feed`.
    pub fn spectate(&mut self, feed: Feed) {
        self.feed = Some(feed);
    }

    /// The core, before it runs (to describe its world to spectators).
    pub fn core(&self) -> &ServerCore {
        &self.core
    }

    /// The address actually bound.
    pub fn local_addr(&self) -> Result<SocketAddr, NetError> {
        let addr = self.endpoint.local_addr();
        addr.map_err(|source| NetError::Bind {
            addr: SocketAddr::from(([0, 0, 0, 0], 0)),
            source,
        })
    }

    pub fn fingerprint(&self) -> Fingerprint {
        self.fingerprint
    }

    /// Players at once: `--max-clients`, or the scene's `max_players` if lower.
    pub fn max_clients(&self) -> usize {
        self.core.max_clients()
    }

    /// What the tick loop publishes (for the HTTP endpoint).
    pub fn telemetry(&self) -> Telemetry {
        self.telemetry.clone()
    }

    /// Serves until `shutdown` completes or a `quit` command: then every
    /// client is told `Bye`, the streams are flushed (bounded in time) and
    /// the endpoint closed.
    pub async fn run(
        self,
        mut commands: mpsc::Receiver<OperatorRequest>,
        shutdown: impl Future<Output = ()>,
    ) -> RunSummary {
        let (events_tx, mut events) = mpsc::channel(EVENT_QUEUE);
        let accept = tokio::spawn(accept_loop(
            self.endpoint.clone(),
            events_tx,
            self.gate.clone(),
        ));
        let publisher = self.feed.map(|feed| Publisher::new(feed, &self.core));
        let mut driver = Driver {
            publisher,
            core: self.core,
            gate: self.gate,
            start: Instant::now(),
            peers: HashMap::new(),
            by_conn: HashMap::new(),
            closing: Vec::new(),
            telemetry: self.telemetry.clone(),
            sent: SentCounts::default(),
            step_time: Duration::ZERO,
        };
        tokio::pin!(shutdown);
        let save_every = self.saving.as_ref().map(|s| s.every);
        let mut save_timer = tokio::time::interval(save_every.unwrap_or(Duration::from_secs(3600)));
        save_timer.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        // The first tick is immediate: a fresh start has nothing new to save.
        save_timer.reset();
        let mut saving: Option<JoinHandle<()>> = None;
        let mut commands_open = true;
        let reason = loop {
            let deadline = driver.deadline();
            tokio::select! {
                biased;
                () = &mut shutdown => break "server shutting down",
                // Before the tick: a world slower than its tick keeps the
                // timer always due, and the operator must still be answered.
                request = commands.recv(), if commands_open => match request {
                    Some(request) => {
                        if driver.command(request) {
                            break "server stopped by the operator";
                        }
                    }
                    None => commands_open = false,
                },
                () = tokio::time::sleep_until(deadline) => {
                    driver.tick();
                    // A world slower than its tick keeps the timer always
                    // due: what the connections said meanwhile goes in now.
                    for _ in 0..EVENT_QUEUE {
                        let Ok(event) = events.try_recv() else { break };
                        driver.event(event);
                    }
                }
                Some(event) = events.recv() => driver.event(event),
                _ = save_timer.tick(), if save_every.is_some() => {
                    // One save at a time; a slow disk skips a save, never stalls the tick.
                    if saving.as_ref().is_none_or(JoinHandle::is_finished)
                        && let Some(s) = &self.saving
                    {
                        saving = Some(save_in_background(&s.save, &driver.core));
                    }
                }
            }
            driver.route();
        };
        self.telemetry.stop_accepting();
        if let Some(s) = &self.saving {
            if let Some(previous) = saving.take() {
                let _ = previous.await;
            }
            let _ = save_in_background(&s.save, &driver.core).await;
        }
        tracing::info!("{reason}: saying bye to {} clients", driver.peers.len());
        driver.core.shutdown(reason);
        driver.route();
        let flushed = Instant::now() + FLUSH_TIMEOUT + Duration::from_millis(500);
        for writer in driver.closing.drain(..) {
            let _ = tokio::time::timeout_at(flushed, writer).await;
        }
        accept.abort();
        self.endpoint.close(0u32.into(), reason.as_bytes());
        let _ = tokio::time::timeout(Duration::from_secs(1), self.endpoint.wait_idle()).await;
        driver.summary()
    }
}

/// Captures the world now and saves it on a blocking thread (a file write
/// and fsync must not hold up the tick).
fn save_in_background(save: &SaveState, core: &ServerCore) -> JoinHandle<()> {
    let state = core.save_state();
    let save = Arc::clone(save);
    tokio::task::spawn_blocking(move || save(&state))
}

/// Hands each Initial to the [`Gate`]: a Retry, a connection task, or a
/// refusal before any handshake work.
async fn accept_loop(endpoint: quinn::Endpoint, events: mpsc::Sender<ConnEvent>, gate: Gate) {
    let mut next: ConnId = 0;
    while let Some(incoming) = endpoint.accept().await {
        let remote = incoming.remote_address();
        let verdict = gate.judge(
            remote,
            incoming.remote_address_validated(),
            incoming.may_retry(),
        );
        match verdict {
            Verdict::Retry => {
                if let Err(e) = incoming.retry() {
                    tracing::debug!(%remote, "no retry: {e}");
                }
            }
            Verdict::Accept(slot) => {
                next += 1;
                let accepted = Instant::now();
                let events = events.clone();
                tokio::spawn(connection::serve(next, incoming, events, slot, accepted));
            }
            Verdict::Refuse(why) => {
                tracing::debug!(%remote, "refused: {why}");
                incoming.refuse();
            }
        }
    }
}

/// The core and the connections it talks to.
struct Driver {
    core: ServerCore,
    publisher: Option<Publisher>,
    gate: Gate,
    start: Instant,
    peers: HashMap<ClientId, Peer>,
    by_conn: HashMap<ConnId, ClientId>,
    /// Writers of closed connections still flushing (awaited at shutdown).
    closing: Vec<JoinHandle<()>>,
    telemetry: Telemetry,
    sent: SentCounts,
    /// How long the last wake-up's steps took each.
    step_time: Duration,
}

impl Driver {
    fn now(&self) -> Duration {
        self.start.elapsed()
    }

    fn deadline(&self) -> Instant {
        match self.core.next_deadline() {
            Some(due) => self.start + due,
            None => Instant::now(),
        }
    }

    fn tick(&mut self) {
        let now = self.now();
        // A system call, so only when the stats message that carries it
        // goes, and outside the tick's own timing.
        if self.core.stats_due(now) {
            self.core
                .set_process_cpu(quiver_flags::process::cpu_seconds());
        }
        let began = std::time::Instant::now();
        // As many steps as the last ones say fit in WAKE_BUDGET (one at
        // least), so the loop comes back to commands and connections.
        let fit = WAKE_BUDGET.as_secs_f64() / self.step_time.as_secs_f64().max(1e-6);
        let steps = self.core.tick_at_most(now, fit.min(1e6) as u32);
        let elapsed = began.elapsed();
        if steps > 0 {
            self.step_time = elapsed / steps;
        }
        self.core.record_tick_time(elapsed, steps);
        self.telemetry.observe_tick(elapsed);
        self.telemetry
            .publish(&self.core, self.peers.len(), self.sent);
        if let Some(publisher) = &mut self.publisher {
            publisher.after_tick(&self.core);
        }
        if steps > 0 {
            // Path MTU discovery can grow (or a path change shrink) the limit.
            for (&client, peer) in &mut self.peers {
                if let Some(size) = peer.handle.quic.max_datagram_size()
                    && size != peer.max_datagram
                {
                    peer.max_datagram = size;
                    self.core.set_max_datagram(client, size);
                }
            }
        }
    }

    fn event(&mut self, event: ConnEvent) {
        let now = self.now();
        match event {
            ConnEvent::Opened { conn, handle } => {
                let max_datagram = handle.quic.max_datagram_size().unwrap_or(0);
                let remote = handle.quic.remote_address();
                // The core's `Hello` deadline runs from the accepted Initial,
                // the same deadline the handshake and the stream had.
                let accepted = handle.accepted.saturating_duration_since(self.start);
                let client = self.core.connect(accepted, max_datagram);
                tracing::debug!(client, %remote, max_datagram, "connected");
                self.by_conn.insert(conn, client);
                self.peers.insert(
                    client,
                    Peer {
                        conn,
                        handle,
                        max_datagram,
                        backlog: Backlog::default(),
                    },
                );
            }
            ConnEvent::Stream { conn, bytes } => {
                if let Some(&client) = self.by_conn.get(&conn) {
                    // Connect tokens expire by the wall clock.
                    let unix = std::time::SystemTime::now()
                        .duration_since(std::time::UNIX_EPOCH)
                        .map_or(0, |d| d.as_secs());
                    self.core.set_unix_time(unix);
                    self.core.handle_stream_bytes(now, client, &bytes);
                    self.welcomed(client);
                }
            }
            ConnEvent::Datagram { conn, bytes } => {
                if let Some(&client) = self.by_conn.get(&conn) {
                    self.core.handle_datagram(now, client, &bytes);
                }
            }
            ConnEvent::Closed { conn, reason } => {
                if let Some(client) = self.by_conn.remove(&conn) {
                    tracing::debug!(client, "disconnected: {reason}");
                    self.peers.remove(&client);
                    self.core.disconnect(client, &reason);
                }
            }
        }
    }

    /// Frees a welcomed client's setup slot: players are bounded by the
    /// core's `max_clients`, not by the room for connections being set up.
    fn welcomed(&mut self, client: ClientId) {
        if let Some(peer) = self.peers.get_mut(&client)
            && peer.handle.setup.is_some()
            && self.core.session(client).map(|s| s.phase) == Some(Phase::Playing)
        {
            peer.handle.setup = None;
        }
    }

    /// Runs an operator command; true for `quit`.
    fn command(&mut self, request: OperatorRequest) -> bool {
        let answer = match &request.command {
            OperatorCommand::TickRate(hz) => self
                .core
                .set_tick_rate(*hz)
                .map(|()| format!("ok: tick rate {hz} Hz")),
            OperatorCommand::Kick { client, reason } => {
                if self.core.session(*client).is_some() {
                    self.core.kick(*client, reason);
                    Ok(format!("ok: kicked {client}"))
                } else {
                    Err(format!("kick: no client {client}"))
                }
            }
            OperatorCommand::Status => {
                let mut named = self.gate.counters().named().to_vec();
                named.extend(self.spectator_counters());
                Ok(status::status_line(&self.core, &named))
            }
            OperatorCommand::Players => Ok(status::player_lines(&self.core)),
            OperatorCommand::Help => Ok(USAGE.to_string()),
            OperatorCommand::Quit => Ok("ok: shutting down".to_string()),
        };
        let quit = request.command == OperatorCommand::Quit;
        let _ = request.reply.send(answer);
        quit
    }

    /// The spectator feed's counts, for `status`.
    fn spectator_counters(&self) -> Vec<(&'static str, u64)> {
        let Some(publisher) = &self.publisher else {
            return Vec::new();
        };
        let feed = publisher.feed();
        let c = feed.counters();
        let load = |a: &std::sync::atomic::AtomicU64| a.load(std::sync::atomic::Ordering::Relaxed);
        vec![
            ("spectators", feed.spectators() as u64),
            ("spectators_admitted", load(&c.admitted)),
            ("spectators_refused", load(&c.refused)),
            ("spectator_frames_sent", load(&c.frames_sent)),
            ("spectator_frames_dropped", load(&c.frames_dropped)),
            ("spectator_bad_messages", load(&c.bad_messages)),
            ("spectators_stalled", load(&c.stalled)),
        ]
    }

    /// Logs what happened and hands everything the core queued to the
    /// connections.
    fn route(&mut self) {
        while let Some(event) = self.core.poll_event() {
            log::event(&event);
            self.telemetry.event(&event);
        }
        while let Some(transmit) = self.core.poll_transmit() {
            match transmit {
                Transmit::Datagram { client, bytes } => self.send_datagram(client, bytes),
                Transmit::Control { client, frame } => {
                    let Some(peer) = self.peers.get(&client) else {
                        continue;
                    };
                    if peer
                        .handle
                        .control
                        .try_send(Outgoing::Frame(frame))
                        .is_err()
                        && let Some(peer) = self.forget(client)
                    {
                        tracing::warn!(client, "control stream backed up: closing");
                        let quic = &peer.handle.quic;
                        quic.close(1u32.into(), b"control stream backed up");
                        self.core.disconnect(client, "control stream backed up");
                    }
                }
                Transmit::Close { client, reason } => {
                    if let Some(peer) = self.forget(client) {
                        let quic = peer.handle.quic.clone();
                        if peer
                            .handle
                            .control
                            .try_send(Outgoing::Close(reason))
                            .is_err()
                        {
                            quic.close(1u32.into(), b"closed");
                        }
                        // A writer stuck on a client that reads nothing must not
                        // keep the connection open.
                        tokio::spawn(async move {
                            tokio::time::sleep(FLUSH_TIMEOUT * 2).await;
                            quic.close(1u32.into(), b"closed");
                        });
                        self.closing.retain(|w| !w.is_finished());
                        self.closing.push(peer.handle.writer);
                    }
                }
            }
        }
    }

    fn send_datagram(&mut self, client: ClientId, bytes: Bytes) {
        let now = self.now();
        let Some(peer) = self.peers.get_mut(&client) else {
            return;
        };
        let space = peer.handle.quic.datagram_send_buffer_space();
        if !peer.backlog.admits(now, space) {
            self.sent.backlogged += 1;
            tracing::debug!(
                client,
                "datagram not queued: the queue has not emptied for {:?}",
                backlog::MAX_BACKLOG
            );
            return;
        }
        if let Some(publisher) = &mut self.publisher {
            publisher.sent(client, bytes.len());
        }
        let len = bytes.len() as u64;
        match peer.handle.quic.send_datagram(bytes) {
            Ok(()) => {
                self.sent.datagrams += 1;
                self.sent.bytes += len;
            }
            Err(SendDatagramError::TooLarge) => {
                let size = peer.handle.quic.max_datagram_size().unwrap_or(0);
                peer.max_datagram = size;
                self.core.set_max_datagram(client, size);
            }
            Err(e) => tracing::debug!(client, "datagram not sent: {e}"),
        }
    }

    fn forget(&mut self, client: ClientId) -> Option<Peer> {
        let peer = self.peers.remove(&client)?;
        self.by_conn.remove(&peer.conn);
        Some(peer)
    }

    fn summary(&self) -> RunSummary {
        let c = self.core.counters();
        RunSummary {
            ticks: c.ticks,
            joins: c.joins,
            snapshot_datagrams: c.snapshot_datagrams,
            tick_ms_p50: self.core.tick_ms_total().quantile(0.5),
            tick_ms_p99: self.core.tick_ms_total().quantile(0.99),
        }
    }
}

/// UDP socket buffers asked for (the kernel caps them at `net.core.rmem_max`
/// / `wmem_max`): hundreds of clients share the server's one socket, and a
/// long tick must not overflow the default ~200 KiB.
pub const SOCKET_BUFFER: usize = 4 << 20;

/// A UDP socket bound to `addr` with [`SOCKET_BUFFER`]-sized buffers.
fn udp_socket(addr: SocketAddr) -> std::io::Result<std::net::UdpSocket> {
    use socket2::{Domain, Protocol, Socket, Type};
    let socket = Socket::new(Domain::for_address(addr), Type::DGRAM, Some(Protocol::UDP))?;
    // Best effort: a smaller buffer still works, only less tolerant of stalls.
    let _ = socket.set_recv_buffer_size(SOCKET_BUFFER);
    let _ = socket.set_send_buffer_size(SOCKET_BUFFER);
    if addr.is_ipv6() {
        // Let `[::]` take IPv4 too, as quinn's own bind does.
        let _ = socket.set_only_v6(false);
    }
    socket.bind(&addr.into())?;
    Ok(socket.into())
}
