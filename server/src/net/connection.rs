//! One task per QUIC connection: handshake, the client's control stream, then
//! every stream chunk and datagram forwarded to the driver as a
//! [`ConnEvent`]; a writer task owns the send half of the stream. The
//! handshake and the stream's opening share the one setup deadline that the
//! core then holds `Hello` to ([`SETUP_TIMEOUT`] from the accepted Initial).

use std::time::Duration;

use bytes::Bytes;
use quiver_protocol::ALPN;
use tokio::sync::mpsc;
use tokio::task::JoinHandle;
use tokio::time::Instant;

use super::gate::{SETUP_TIMEOUT, SetupSlot};

/// The driver's name for a connection (not the core's `ClientId`).
pub type ConnId = u64;
/// How long a close waits for the control stream to be acknowledged.
pub const FLUSH_TIMEOUT: Duration = Duration::from_secs(2);
/// Control frames waiting for one slow client before it is dropped.
const CONTROL_QUEUE: usize = 256;
/// Largest stream chunk read at once.
const CHUNK: usize = 64 * 1024;

/// What a connection task tells the driver, in order.
#[derive(Debug)]
pub enum ConnEvent {
    Opened { conn: ConnId, handle: ConnHandle },
    Stream { conn: ConnId, bytes: Bytes },
    Datagram { conn: ConnId, bytes: Bytes },
    Closed { conn: ConnId, reason: String },
}

/// What the driver sends on a connection's control stream.
#[derive(Debug)]
pub enum Outgoing {
    Frame(Vec<u8>),
    /// Finish the stream, wait for it to be acknowledged, close with `reason`.
    Close(String),
}

/// The driver's handle on an open connection.
#[derive(Debug)]
pub struct ConnHandle {
    pub quic: quinn::Connection,
    pub control: mpsc::Sender<Outgoing>,
    pub writer: JoinHandle<()>,
    /// When its Initial was accepted: the setup deadline runs from here.
    pub accepted: Instant,
    /// Its place among the connections being set up, until the `Welcome`.
    pub setup: Option<SetupSlot>,
}

/// Runs one incoming connection, accepted at `accepted` and holding `slot`
/// while it is set up, until it ends.
pub async fn serve(
    conn: ConnId,
    incoming: quinn::Incoming,
    events: mpsc::Sender<ConnEvent>,
    slot: SetupSlot,
    accepted: Instant,
) {
    let remote = incoming.remote_address();
    let deadline = accepted + SETUP_TIMEOUT;
    let quic = match handshake(incoming, deadline).await {
        Ok(quic) => quic,
        Err(reason) => {
            tracing::info!(%remote, "connection refused: {reason}");
            return;
        }
    };
    let (send, recv) = match tokio::time::timeout_at(deadline, quic.accept_bi()).await {
        Ok(Ok(streams)) => streams,
        Ok(Err(e)) => {
            tracing::info!(%remote, "connection closed before its control stream: {e}");
            return;
        }
        Err(_) => {
            quic.close(1u32.into(), b"no control stream");
            tracing::info!(%remote, "no control stream in time; closed");
            return;
        }
    };
    let (control, frames) = mpsc::channel(CONTROL_QUEUE);
    let writer = tokio::spawn(write_control(quic.clone(), send, frames));
    let handle = ConnHandle {
        quic: quic.clone(),
        control,
        writer,
        accepted,
        setup: Some(slot),
    };
    tracing::debug!(%remote, conn, "connection open");
    if events
        .send(ConnEvent::Opened { conn, handle })
        .await
        .is_err()
    {
        return;
    }
    let reason = read(conn, &quic, recv, &events).await;
    let _ = events.send(ConnEvent::Closed { conn, reason }).await;
}

/// The handshake, done by `deadline`, and the checks a connection must pass.
async fn handshake(
    incoming: quinn::Incoming,
    deadline: Instant,
) -> Result<quinn::Connection, String> {
    let connecting = incoming.accept().map_err(|e| e.to_string())?;
    let quic = tokio::time::timeout_at(deadline, connecting)
        .await
        .map_err(|_| "handshake timed out".to_string())?
        .map_err(|e| format!("handshake failed: {e}"))?;
    // rustls already refuses a client without our ALPN; this says so in the log
    // should that ever change.
    let alpn = quic
        .handshake_data()
        .and_then(|d| d.downcast::<quinn::crypto::rustls::HandshakeData>().ok())
        .and_then(|d| d.protocol);
    if alpn.as_deref() != Some(ALPN) {
        quic.close(1u32.into(), b"wrong ALPN");
        return Err(format!("ALPN {alpn:?} is not quiver/1"));
    }
    if quic.max_datagram_size().is_none() {
        quic.close(1u32.into(), b"datagrams needed");
        return Err("the client does not take datagrams".into());
    }
    Ok(quic)
}

/// Forwards stream chunks and datagrams until the connection ends; returns why.
async fn read(
    conn: ConnId,
    quic: &quinn::Connection,
    mut recv: quinn::RecvStream,
    events: &mpsc::Sender<ConnEvent>,
) -> String {
    let mut stream_open = true;
    loop {
        let event = tokio::select! {
            chunk = recv.read_chunk(CHUNK, true), if stream_open => match chunk {
                Ok(Some(chunk)) => ConnEvent::Stream { conn, bytes: chunk.bytes },
                Ok(None) => {
                    stream_open = false;
                    continue;
                }
                Err(e) => return format!("control stream: {e}"),
            },
            datagram = quic.read_datagram() => match datagram {
                Ok(bytes) => ConnEvent::Datagram { conn, bytes },
                Err(e) => return e.to_string(),
            },
        };
        if events.send(event).await.is_err() {
            return "server stopped".into();
        }
    }
}

/// Writes control frames in order; on `Close`, finishes the stream, waits
/// (bounded) for the client to acknowledge it, then closes the connection.
async fn write_control(
    quic: quinn::Connection,
    mut send: quinn::SendStream,
    mut frames: mpsc::Receiver<Outgoing>,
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
