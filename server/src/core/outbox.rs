//! What the core has queued for the driver to send, in order: datagrams,
//! control frames and closes. The driver drains it with
//! [`ServerCore::poll_transmit`](super::ServerCore::poll_transmit).

use std::collections::VecDeque;

use bytes::Bytes;
use quiver_protocol::control::{self, ServerControl};

use super::session::ClientId;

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

/// The queue of [`Transmit`]s, oldest first.
#[derive(Debug, Default)]
pub struct Outbox {
    queue: VecDeque<Transmit>,
}

impl Outbox {
    /// Queues `message` on `client`'s control stream.
    pub fn control(&mut self, client: ClientId, message: &ServerControl) {
        // Encoding our own message type cannot fail short of a 16 MiB scene.
        match control::encode_frame(message) {
            Ok(frame) => self.queue.push_back(Transmit::Control { client, frame }),
            Err(e) => self.close(client, &format!("server could not encode a message: {e}")),
        }
    }

    pub fn datagram(&mut self, client: ClientId, bytes: Bytes) {
        self.queue.push_back(Transmit::Datagram { client, bytes });
    }

    /// Queues closing `client`'s connection once its stream is flushed.
    pub fn close(&mut self, client: ClientId, reason: &str) {
        self.queue.push_back(Transmit::Close {
            client,
            reason: reason.to_string(),
        });
    }

    pub fn pop(&mut self) -> Option<Transmit> {
        self.queue.pop_front()
    }
}
