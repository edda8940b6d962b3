//! What the client has queued: transmissions for the driver
//! ([`ClientCore::poll_transmit`](super::ClientCore::poll_transmit)) and
//! events for its user ([`ClientCore::poll_event`](super::ClientCore::poll_event)).

use std::collections::VecDeque;

/// Something for the driver to send.
#[derive(Clone, Debug, PartialEq)]
pub enum ClientTransmit {
    Control(Vec<u8>),
    Datagram(Vec<u8>),
    Close(String),
}

/// Something that happened, for the driver's user (polled with
/// [`ClientCore::poll_event`](super::ClientCore::poll_event)). At most
/// [`MAX_EVENTS`] wait; older ones are dropped when nobody polls.
#[derive(Clone, Debug, PartialEq)]
pub enum ClientEvent {
    /// Joined: the `Welcome` is in [`ClientCore::welcome`](super::ClientCore::welcome).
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
    /// The state is in [`ClientCore::snapshots`](super::ClientCore::snapshots).
    Snapshot { tick: u64, complete: bool },
    /// The server's answer to an admin command.
    AdminReply { ok: bool, text: String },
    /// The session ended: kicked, told bye, left, or the transport is gone.
    Closed { reason: String },
}

/// Events kept for a driver that does not poll them.
pub const MAX_EVENTS: usize = 1024;

#[derive(Debug, Default)]
pub struct Outbox {
    transmits: VecDeque<ClientTransmit>,
    events: VecDeque<ClientEvent>,
}

impl Outbox {
    pub fn send(&mut self, transmit: ClientTransmit) {
        self.transmits.push_back(transmit);
    }

    pub fn next_transmit(&mut self) -> Option<ClientTransmit> {
        self.transmits.pop_front()
    }

    /// Queues `event`, dropping the oldest beyond [`MAX_EVENTS`].
    pub fn event(&mut self, event: ClientEvent) {
        if self.events.len() >= MAX_EVENTS {
            self.events.pop_front();
        }
        self.events.push_back(event);
    }

    pub fn next_event(&mut self) -> Option<ClientEvent> {
        self.events.pop_front()
    }
}
