//! What happened to whom, for the driver to log (and to tell an
//! orchestrator): the core has no logger, so it queues these and the driver
//! drains them with [`ServerCore::poll_event`](super::ServerCore::poll_event),
//! as it drains what to send.

use std::collections::VecDeque;

use super::session::ClientId;

/// Who changed the tick rate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RateCause {
    /// An operator or an admin session.
    Operator,
    /// The adaptive tick rate, following the load.
    Adaptive,
    /// The state file's rate on resuming.
    Resume,
}

impl RateCause {
    pub fn as_str(self) -> &'static str {
        match self {
            RateCause::Operator => "operator",
            RateCause::Adaptive => "adaptive",
            RateCause::Resume => "resume",
        }
    }
}

/// One thing an operator wants a log line for.
#[derive(Clone, Debug, PartialEq)]
pub enum ServerEvent {
    /// Welcomed, with an avatar.
    Joined {
        client: ClientId,
        name: String,
        admin: bool,
    },
    /// `Hello` refused (the `Kick` reason).
    Refused {
        client: ClientId,
        name: String,
        reason: String,
    },
    /// Closed by the server: an operator, an admin, a budget, a timeout.
    Kicked {
        client: ClientId,
        name: String,
        reason: String,
    },
    /// A player gone by its own doing (`Bye`, or its connection lost).
    Left {
        client: ClientId,
        name: String,
        reason: String,
    },
    TickRate {
        from_hz: u32,
        to_hz: u32,
        cause: RateCause,
    },
}

/// Events kept for a driver that does not drain them (a test or a bench
/// driving the core by hand); past it the oldest go.
const MAX_QUEUED: usize = 4096;

/// The queue of [`ServerEvent`]s, oldest first.
#[derive(Debug, Default)]
pub struct Events {
    queue: VecDeque<ServerEvent>,
}

impl Events {
    pub fn push(&mut self, event: ServerEvent) {
        if self.queue.len() >= MAX_QUEUED {
            self.queue.pop_front();
        }
        self.queue.push_back(event);
    }

    pub fn pop(&mut self) -> Option<ServerEvent> {
        self.queue.pop_front()
    }
}
