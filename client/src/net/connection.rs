//! [`Connection`]: one QUIC connection to a server running a [`ClientCore`].
//!
//! `next_event` reads the control stream and the datagrams itself (quinn's
//! reads are cancel-safe), feeds the core and hands back its events; it is
//! cancel-safe. A writer task owns the send half of the control stream, so a
//! frame is never half-written when a caller drops a future. Reading in the
//! caller's task, not a reader task's, saves every datagram a task wake-up
//! and a queue hop: a swarm's process receives thousands a second.

use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr};
use std::sync::Arc;
use std::time::{Duration, Instant};

use bytes::Bytes;
use quinn::crypto::rustls::QuicClientConfig;
use quiver_protocol::control::AdminCommand;
use quiver_protocol::{ALPN, fingerprint};
use tokio::sync::mpsc;
use tokio::task::JoinHandle;

use super::error::NetError;
use super::verify::{self, CertPin};
use crate::core::{ClientCore, ClientEvent, ClientOptions, ClientTransmit, Controls};

/// How long a close waits for the control stream to be acknowledged.
const FLUSH_TIMEOUT: Duration = Duration::from_secs(2);
/// Largest stream chunk read at once.
const CHUNK: usize = 64 * 1024;
/// Datagram bytes quinn holds for `next_event` before it drops the oldest:
/// a quarter of a second of a playground bot's snapshots (300 to 450 bytes, 30
/// a second), more of small deltas. A client that falls behind keeps the
/// newest few, which are all its interpolation and prediction use, instead
/// of queueing seconds of stale ones, which would also delay its `Pong`s,
/// raise its measured round trip and its input lead, and keep it behind.
/// Stream chunks are never dropped.
const DATAGRAM_RECEIVE_BUFFER: usize = 3 * 1024;

/// Where to connect and how to trust the server.
#[derive(Clone, Debug)]
pub struct ConnectOptions {
    pub addr: SocketAddr,
    pub pin: CertPin,
    pub name: String,
    pub token: Option<String>,
    /// The TLS server name sent (the pin, not the name, decides trust).
    pub server_name: String,
    /// The ALPN offered: [`ALPN`] (another value only to test refusal).
    pub alpn: Vec<u8>,
    /// How long connecting may take in all. QUIC also ends a handshake that
    /// hears nothing from the server for `idle_timeout`, so on a lossy path
    /// raise both.
    pub handshake_timeout: Duration,
    /// Probe for a closed port beside the handshake ([`port_closed`]), so
    /// that a server not running is said at once.
    pub probe_closed_port: bool,
    /// QUIC keep-alive, so an idle client is not timed out by the transport.
    pub keep_alive: Duration,
    pub idle_timeout: Duration,
}

impl ConnectOptions {
    pub fn new(addr: SocketAddr, pin: CertPin, name: &str) -> Self {
        Self {
            addr,
            pin,
            name: name.to_string(),
            token: None,
            server_name: "localhost".into(),
            alpn: ALPN.to_vec(),
            handshake_timeout: Duration::from_secs(5),
            probe_closed_port: true,
            keep_alive: Duration::from_secs(2),
            idle_timeout: Duration::from_secs(15),
        }
    }
}

enum Outgoing {
    Frame(Vec<u8>),
    Close(String),
}

/// What one read of the connection gave.
enum Received {
    Stream(Bytes),
    Datagram(Bytes),
    /// The server finished the control stream (datagrams may still come).
    Finished,
    Closed(String),
}

/// A live session with a server.
#[derive(Debug)]
pub struct Connection {
    core: ClientCore,
    start: Instant,
    /// Held so the UDP endpoint lives as long as the connection (it may be shared).
    _endpoint: quinn::Endpoint,
    quic: quinn::Connection,
    /// The control stream's receive half; `None` once the server finished it.
    recv: Option<quinn::RecvStream>,
    control: mpsc::UnboundedSender<Outgoing>,
    writer: JoinHandle<()>,
    transport_gone: bool,
    /// Datagrams handed to the core.
    datagrams_read: u64,
}

impl std::fmt::Debug for Outgoing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Outgoing::Frame(b) => write!(f, "Frame({} bytes)", b.len()),
            Outgoing::Close(r) => write!(f, "Close({r})"),
        }
    }
}

/// The first wait before asking again after the server refused a new
/// connection, doubled each time up to [`REFUSED_BACKOFF_MAX`].
const REFUSED_BACKOFF: Duration = Duration::from_millis(50);
const REFUSED_BACKOFF_MAX: Duration = Duration::from_millis(800);

impl Connection {
    /// Connects, opens the control stream and sends `Hello`. The `Welcome`
    /// arrives later, as [`ClientEvent::Welcome`] from [`Connection::next_event`].
    pub async fn connect(options: ConnectOptions) -> Result<Self, NetError> {
        let endpoint = client_endpoint(options.addr)?;
        Self::connect_on(endpoint, options, ClientOptions::default()).await
    }

    /// Connects over an existing `endpoint` (many clients can share one UDP
    /// socket), with `client` options for the core.
    pub async fn connect_on(
        endpoint: quinn::Endpoint,
        options: ConnectOptions,
        client: ClientOptions,
    ) -> Result<Self, NetError> {
        let addr = options.addr;
        let (tls, refused) = verify::client_tls_reporting(options.pin.clone(), &options.alpn)?;
        let quic = QuicClientConfig::try_from(tls).map_err(|e| NetError::Quic(e.to_string()))?;
        let mut config = quinn::ClientConfig::new(Arc::new(quic));
        config.transport_config(Arc::new(client_transport(&options)?));
        let fail = |reason: String| NetError::Connect { addr, reason };
        let timeout = options.handshake_timeout;
        let deadline = tokio::time::Instant::now() + timeout;
        let no_answer = || {
            fail(format!(
                "no answer within {} s (is the server running, and its UDP port reachable?)",
                timeout.as_secs_f64()
            ))
        };
        let mut backoff = REFUSED_BACKOFF;
        let quic = loop {
            let connecting = endpoint
                .connect_with(config.clone(), addr, &options.server_name)
                .map_err(|e| fail(e.to_string()))?;
            let attempt = tokio::select! {
                done = tokio::time::timeout_at(deadline, connecting) => done.map_err(|_| no_answer())?,
                () = port_closed(addr, options.probe_closed_port) => {
                    return Err(NetError::NotListening { addr });
                }
            };
            match attempt {
                Ok(quic) => break quic,
                // The server's admission gate refuses a source with too many
                // connections being set up at once (a load test's bots share
                // one address): those finish within a round trip or two, so
                // asking again shortly, within the same deadline, gets in.
                Err(quinn::ConnectionError::ConnectionClosed(close))
                    if close.error_code == quinn::TransportErrorCode::CONNECTION_REFUSED
                        && tokio::time::Instant::now() + backoff < deadline =>
                {
                    tokio::time::sleep(backoff).await;
                    backoff = (backoff * 2).min(REFUSED_BACKOFF_MAX);
                }
                Err(e) => {
                    return Err(match refused.fingerprint() {
                        Some(presented) => NetError::FingerprintMismatch {
                            addr,
                            presented: fingerprint::to_hex(&presented),
                            expected: fingerprint::to_hex(&options.pin.fingerprint()),
                        },
                        None => fail(e.to_string()),
                    });
                }
            }
        };
        if quic.max_datagram_size().is_none() {
            quic.close(0u32.into(), b"datagrams needed");
            return Err(NetError::NoDatagrams);
        }
        let (send, recv) = tokio::time::timeout(options.handshake_timeout, quic.open_bi())
            .await
            .map_err(|_| fail("opening the control stream timed out".into()))??;
        let (control, control_rx) = mpsc::unbounded_channel();
        let writer = tokio::spawn(write_control(quic.clone(), send, control_rx));
        let start = Instant::now();
        let mut connection = Self {
            core: ClientCore::with_options(Duration::ZERO, &options.name, options.token, client),
            start,
            _endpoint: endpoint,
            quic,
            recv: Some(recv),
            control,
            writer,
            transport_gone: false,
            datagrams_read: 0,
        };
        connection.flush();
        Ok(connection)
    }

    /// Time since the connection was made (the core's clock).
    pub fn now(&self) -> Duration {
        self.start.elapsed()
    }

    /// Datagrams dropped on arrival because this client was too far behind
    /// to use them (see [`DATAGRAM_RECEIVE_BUFFER`]): those the transport
    /// received and `next_event` has not read (the few still waiting count).
    pub fn datagrams_shed(&self) -> u64 {
        let received = self.quic.stats().frame_rx.datagram;
        received.saturating_sub(self.datagrams_read)
    }

    pub fn core(&self) -> &ClientCore {
        &self.core
    }

    /// The QUIC connection (round-trip time, datagram size, statistics).
    pub fn quic(&self) -> &quinn::Connection {
        &self.quic
    }

    /// The next event; `None` once the connection is closed and every event
    /// was handed out. Cancel-safe: wrap it in `tokio::time::timeout`.
    pub async fn next_event(&mut self) -> Option<ClientEvent> {
        loop {
            self.flush();
            if let Some(event) = self.core.poll_event() {
                return Some(event);
            }
            if self.transport_gone {
                return None;
            }
            let item = Self::receive(&self.quic, &mut self.recv).await;
            let now = self.now();
            match item {
                Received::Stream(bytes) => self.core.handle_stream_bytes(now, &bytes),
                Received::Datagram(bytes) => {
                    self.datagrams_read += 1;
                    self.core.handle_datagram(now, &bytes);
                }
                Received::Finished => self.recv = None,
                Received::Closed(reason) => {
                    self.transport_gone = true;
                    self.core.transport_closed(&reason);
                }
            }
        }
    }

    /// The next stream chunk or datagram; cancel-safe, as quinn's reads are.
    async fn receive(quic: &quinn::Connection, recv: &mut Option<quinn::RecvStream>) -> Received {
        let stream = async {
            match recv {
                Some(recv) => recv.read_chunk(CHUNK, true).await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            chunk = stream => match chunk {
                Ok(Some(chunk)) => Received::Stream(chunk.bytes),
                Ok(None) => Received::Finished,
                Err(e) => Received::Closed(e.to_string()),
            },
            datagram = quic.read_datagram() => match datagram {
                Ok(bytes) => Received::Datagram(bytes),
                Err(e) => Received::Closed(e.to_string()),
            },
        }
    }

    /// The frame's work (see [`ClientCore::update`]): inputs for the ticks
    /// that became due, prediction, probes; then sends what it produced.
    pub fn update(&mut self, controls: Controls) {
        let now = self.now();
        self.core.update(now, controls);
        self.flush();
    }

    /// Sends this tick's input; returns its sequence number.
    pub fn send_input(
        &mut self,
        tick: u64,
        movement: [f32; 3],
        jump: bool,
        grab: bool,
    ) -> Result<u32, NetError> {
        let sequence = self.core.send_input(tick, movement, jump, grab)?;
        self.flush();
        Ok(sequence)
    }

    /// Sends an admin command (honoured only with the server's admin token).
    pub fn admin(&mut self, command: AdminCommand) {
        self.core.admin(command);
        self.flush();
    }

    /// Says `Bye`, waits (bounded) for it to be delivered, and closes.
    pub async fn leave(mut self) {
        self.core.leave();
        self.flush();
        let writer = std::mem::replace(&mut self.writer, tokio::spawn(async {}));
        let _ = tokio::time::timeout(FLUSH_TIMEOUT + Duration::from_secs(1), writer).await;
        // The endpoint may be shared with other clients: wait for this connection only.
        let _ = tokio::time::timeout(Duration::from_secs(1), self.quic.closed()).await;
    }

    /// Hands what the core wants sent to the connection.
    fn flush(&mut self) {
        while let Some(transmit) = self.core.poll_transmit() {
            match transmit {
                ClientTransmit::Control(frame) => {
                    let _ = self.control.send(Outgoing::Frame(frame));
                }
                ClientTransmit::Datagram(bytes) => {
                    if let Err(e) = self.quic.send_datagram(Bytes::from(bytes)) {
                        tracing::debug!("datagram not sent: {e}");
                    }
                }
                ClientTransmit::Close(reason) => {
                    let _ = self.control.send(Outgoing::Close(reason));
                }
            }
        }
    }
}

impl Drop for Connection {
    /// Dropping a connection closes it at once (use [`Connection::leave`] to
    /// say `Bye` first).
    fn drop(&mut self) {
        self.quic.close(0u32.into(), b"client dropped");
    }
}

/// Completes only when `addr` answers a probe with "port unreachable":
/// nothing listens there. QUIC itself never hears of the ICMP error (its
/// socket is not connected), so a probe from a connected socket asks. Where
/// ICMP is filtered or something listens, this never completes.
async fn port_closed(addr: SocketAddr, probe: bool) {
    if probe && let Some(()) = probe_port(addr).await {
        return;
    }
    std::future::pending().await
}

async fn probe_port(addr: SocketAddr) -> Option<()> {
    let local = match addr {
        SocketAddr::V4(_) => SocketAddr::from((Ipv4Addr::UNSPECIFIED, 0)),
        SocketAddr::V6(_) => SocketAddr::from((Ipv6Addr::UNSPECIFIED, 0)),
    };
    let socket = tokio::net::UdpSocket::bind(local).await.ok()?;
    socket.connect(addr).await.ok()?;
    let mut buffer = [0u8; 64];
    // Two tries: the first ICMP error of a path can be rate-limited away.
    for _ in 0..2 {
        // An empty datagram: a QUIC server ignores it.
        socket.send(&[]).await.ok()?;
        let wait = tokio::time::timeout(PROBE_WAIT, socket.recv(&mut buffer)).await;
        if let Ok(Err(e)) = wait
            && e.kind() == std::io::ErrorKind::ConnectionRefused
        {
            return Some(());
        }
    }
    None
}

/// How long each closed-port probe waits for the ICMP error.
const PROBE_WAIT: Duration = Duration::from_millis(300);

/// The QUIC transport settings of a client connection: keep-alive and idle
/// timeout as `options` say, and [`DATAGRAM_RECEIVE_BUFFER`].
pub fn client_transport(options: &ConnectOptions) -> Result<quinn::TransportConfig, NetError> {
    let mut transport = quinn::TransportConfig::default();
    transport.keep_alive_interval(Some(options.keep_alive));
    transport.max_idle_timeout(Some(
        quinn::IdleTimeout::try_from(options.idle_timeout)
            .map_err(|e| NetError::Quic(e.to_string()))?,
    ));
    transport.datagram_receive_buffer_size(Some(DATAGRAM_RECEIVE_BUFFER));
    Ok(transport)
}

/// UDP socket buffers asked for (the kernel caps them at `net.core.rmem_max`
/// / `wmem_max`): a swarm of clients shares one socket, and a short stall of
/// its driver must not overflow the default ~200 KiB.
pub const SOCKET_BUFFER: usize = 4 << 20;

/// A client UDP endpoint for connections to `server`: on loopback when the
/// server is, else on the unspecified address of its family.
pub fn client_endpoint(server: SocketAddr) -> Result<quinn::Endpoint, NetError> {
    let local_ip = match server.ip() {
        ip if ip.is_loopback() => ip,
        IpAddr::V4(_) => IpAddr::V4(Ipv4Addr::UNSPECIFIED),
        IpAddr::V6(_) => IpAddr::V6(Ipv6Addr::UNSPECIFIED),
    };
    let socket = udp_socket(SocketAddr::new(local_ip, 0)).map_err(NetError::Socket)?;
    quinn::Endpoint::new(
        quinn::EndpointConfig::default(),
        None,
        socket,
        Arc::new(quinn::TokioRuntime),
    )
    .map_err(NetError::Socket)
}

/// A UDP socket bound to `addr` with [`SOCKET_BUFFER`]-sized buffers.
pub fn udp_socket(addr: SocketAddr) -> std::io::Result<std::net::UdpSocket> {
    use socket2::{Domain, Protocol, Socket, Type};
    let socket = Socket::new(Domain::for_address(addr), Type::DGRAM, Some(Protocol::UDP))?;
    // Best effort: a smaller buffer still works, only less tolerant of stalls.
    let _ = socket.set_recv_buffer_size(SOCKET_BUFFER);
    let _ = socket.set_send_buffer_size(SOCKET_BUFFER);
    socket.bind(&addr.into())?;
    Ok(socket.into())
}

/// Writes control frames in order; on `Close`, finishes the stream, waits
/// (bounded) for the server to acknowledge it, then closes the connection.
async fn write_control(
    quic: quinn::Connection,
    mut send: quinn::SendStream,
    mut frames: mpsc::UnboundedReceiver<Outgoing>,
) {
    while let Some(item) = frames.recv().await {
        match item {
            Outgoing::Frame(frame) => {
                if let Err(e) = send.write_all(&frame).await {
                    tracing::debug!("control stream closed: {e}");
                    return;
                }
            }
            Outgoing::Close(reason) => {
                let _ = send.finish();
                let _ = tokio::time::timeout(FLUSH_TIMEOUT, send.stopped()).await;
                quic.close(0u32.into(), reason.as_bytes());
                return;
            }
        }
    }
}
