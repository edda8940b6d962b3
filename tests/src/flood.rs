//! Connection floods against a server on loopback, for the hostile tests and
//! the measurements behind `docs/PERFORMANCE.md` ("Under attack"):
//!
//! - [`raw_initials`]: QUIC Initials (each a real ClientHello for a new
//!   connection, made by quinn-proto with no socket) sent from one UDP
//!   socket that never answers, the way a spoofing or lazy attacker opens
//!   connections it never finishes; what comes back is counted, so the same
//!   call measures the server's amplification;
//! - [`handshakes`]: full handshakes with quinn (answering a Retry, as a
//!   real host would) that then never open the control stream.
//!
//! Every flood goes to a loopback address only, from a loopback address
//! chosen by the caller (Linux routes all of 127.0.0.0/8 to `lo`, so each
//! flood can be a source of its own), and is bounded in count and time.

use std::net::{IpAddr, SocketAddr};
use std::sync::Arc;
use std::time::{Duration, Instant};

use quiver_client::net::{CertPin, verify};
use quiver_protocol::ALPN;

/// What a flood sent and what came back to it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FloodReport {
    /// Connection attempts made.
    pub attempts: usize,
    /// UDP payload bytes sent.
    pub bytes_sent: u64,
    /// UDP payload bytes the server sent back, and in how many datagrams.
    pub bytes_back: u64,
    pub datagrams_back: u64,
    /// Full handshakes only: attempts that completed the handshake, and
    /// those refused or timed out.
    pub handshakes: usize,
    pub failed: usize,
}

impl FloodReport {
    /// Bytes back per byte sent.
    pub fn amplification(&self) -> f64 {
        self.bytes_back as f64 / (self.bytes_sent as f64).max(1.0)
    }
}

/// A flood's target, source and pace.
#[derive(Clone, Debug)]
pub struct Flood {
    pub server: SocketAddr,
    /// The loopback address to send from.
    pub from: IpAddr,
    pub pin: CertPin,
    pub count: usize,
    pub per_sec: u32,
    /// How long to keep counting answers after the last attempt.
    pub linger: Duration,
}

#[derive(Debug, thiserror::Error)]
pub enum FloodError {
    #[error("floods go from and to loopback only (from {from} to {server})")]
    NotLoopback { from: IpAddr, server: SocketAddr },
    #[error("socket: {0}")]
    Io(#[from] std::io::Error),
    #[error("TLS: {0}")]
    Tls(String),
    #[error("quinn-proto made no Initial: {0}")]
    Connect(String),
}

impl Flood {
    fn check(&self) -> Result<(), FloodError> {
        if self.server.ip().is_loopback() && self.from.is_loopback() {
            Ok(())
        } else {
            Err(FloodError::NotLoopback {
                from: self.from,
                server: self.server,
            })
        }
    }

    fn client_config(&self) -> Result<quinn::ClientConfig, FloodError> {
        let tls = verify::client_tls(self.pin.clone(), ALPN)
            .map_err(|e| FloodError::Tls(e.to_string()))?;
        let quic = quinn::crypto::rustls::QuicClientConfig::try_from(tls)
            .map_err(|e| FloodError::Tls(e.to_string()))?;
        Ok(quinn::ClientConfig::new(Arc::new(quic)))
    }

    /// When attempt `i` is due, counted from the start.
    fn due(&self, i: usize) -> Duration {
        Duration::from_secs_f64(i as f64 / f64::from(self.per_sec.max(1)))
    }
}

/// Sends `flood.count` Initials at `flood.per_sec` from one socket, never
/// answering, and counts every byte the server sends back until
/// `flood.linger` after the last.
pub async fn raw_initials(flood: &Flood) -> Result<FloodReport, FloodError> {
    flood.check()?;
    let config = flood.client_config()?;
    let socket = tokio::net::UdpSocket::bind(SocketAddr::new(flood.from, 0)).await?;
    let mut proto = quinn_proto::Endpoint::new(
        Arc::new(quinn_proto::EndpointConfig::default()),
        None,
        false,
        None,
    );
    let mut report = FloodReport::default();
    let start = tokio::time::Instant::now();
    let mut buf = Vec::with_capacity(1500);
    let mut answer = vec![0u8; 65_536];
    for i in 0..flood.count {
        let due = start + flood.due(i);
        // Count answers while waiting for the next send.
        while tokio::time::Instant::now() < due {
            match tokio::time::timeout_at(due, socket.recv_from(&mut answer)).await {
                Ok(Ok((n, _))) => {
                    report.bytes_back += n as u64;
                    report.datagrams_back += 1;
                }
                Ok(Err(e)) => return Err(e.into()),
                Err(_) => break,
            }
        }
        let now = Instant::now();
        let (_, mut conn) = proto
            .connect(now, config.clone(), flood.server, "localhost")
            .map_err(|e| FloodError::Connect(e.to_string()))?;
        buf.clear();
        let transmit = conn
            .poll_transmit(now, 1, &mut buf)
            .ok_or_else(|| FloodError::Connect("no datagram to send".into()))?;
        socket.send_to(&buf[..transmit.size], flood.server).await?;
        report.attempts += 1;
        report.bytes_sent += transmit.size as u64;
    }
    let end = tokio::time::Instant::now() + flood.linger;
    while let Ok(received) = tokio::time::timeout_at(end, socket.recv_from(&mut answer)).await {
        let (n, _) = received?;
        report.bytes_back += n as u64;
        report.datagrams_back += 1;
    }
    Ok(report)
}

/// Opens `flood.count` connections at `flood.per_sec` from one endpoint,
/// each finishing the handshake (or failing) and then holding the
/// connection without a stream until the server closes it or `flood.linger`
/// after the last attempt.
pub async fn handshakes(flood: &Flood) -> Result<FloodReport, FloodError> {
    flood.check()?;
    let config = flood.client_config()?;
    let socket = std::net::UdpSocket::bind(SocketAddr::new(flood.from, 0))?;
    let endpoint = quinn::Endpoint::new(
        quinn::EndpointConfig::default(),
        None,
        socket,
        Arc::new(quinn::TokioRuntime),
    )?;
    let start = tokio::time::Instant::now();
    let last = start + flood.due(flood.count) + flood.linger;
    let mut attempts = Vec::with_capacity(flood.count);
    for i in 0..flood.count {
        tokio::time::sleep_until(start + flood.due(i)).await;
        let connecting = endpoint.connect_with(config.clone(), flood.server, "localhost");
        attempts.push(tokio::spawn(async move {
            let connection = match connecting {
                Ok(connecting) => tokio::time::timeout_at(last, connecting).await,
                Err(_) => return false,
            };
            match connection {
                Ok(Ok(connection)) => {
                    // Hold it, saying nothing, until the server gives up on it.
                    let _ = tokio::time::timeout_at(last, connection.closed()).await;
                    true
                }
                _ => false,
            }
        }));
    }
    let mut report = FloodReport {
        attempts: flood.count,
        ..FloodReport::default()
    };
    for attempt in attempts {
        match attempt.await {
            Ok(true) => report.handshakes += 1,
            _ => report.failed += 1,
        }
    }
    endpoint.close(0u32.into(), b"flood done");
    Ok(report)
}
