//! A connection's datagram queue: how large it is ([`datagram_queue_bytes`]),
//! and how long it has held something: while it has not emptied for
//! [`MAX_BACKLOG`], the link carries less than the server queues, and new
//! snapshot datagrams are not queued behind the old ones.
//!
//! quinn queues datagrams for as long as the congestion window is full (a
//! window shrunk by loss, a link slower than the budget, the slow start
//! after a blackout) and drops only the oldest once its byte limit is
//! reached. For small snapshots that limit is seconds of them, each older
//! than the next, all sent before the current state. Not queueing while the
//! queue is backlogged lets it drain at the rate the link carries, and the
//! backlog never grows past this much of the server's sending. What is not
//! queued is lost on the way as far as the client and the core know: the
//! client does not acknowledge it, so what it carried is sent again,
//! current. The driver counts it (`quiver_snapshot_datagrams_backlogged`).
//!
//! quinn does not say how old its queued datagrams are, only how much room
//! is left ([`quinn::Connection::datagram_send_buffer_space`]), which is
//! all it takes: the queue is empty when the room is the most ever seen.

use std::time::Duration;

/// How much of a client's budget (s) its connection's datagram queue
/// holds. Datagrams wait there when the link carries less than the server
/// queues (a congestion window shrunk by loss, a slow link), and quinn
/// drops the oldest once the queue is full: so what a client gets is at
/// most this far behind at its budget, where quinn's default (1 MiB) is
/// half a minute at 256 kbit/s, and a gigabyte over a thousand stalled
/// connections. (A queue that does not empty is not added to: [`Backlog`];
/// and a client that falls silent is sent little: `QUIET_AFTER` in
/// `core/snapshots.rs`.)
pub const DATAGRAM_QUEUE_TIME: f64 = 0.25;
/// The smallest datagram queue (bytes): a few full-size datagrams, so the
/// parts of one snapshot never push one another out.
pub const MIN_DATAGRAM_QUEUE: usize = 4 * 1500;

/// The datagram queue of a connection whose client may be sent
/// `client_kbps` (0: no limit, so no size a snapshot keeps to, and quinn's
/// default stays).
pub fn datagram_queue_bytes(client_kbps: u32) -> Option<usize> {
    (client_kbps > 0).then(|| {
        let per_second = f64::from(client_kbps) * 1000.0 / 8.0;
        ((per_second * DATAGRAM_QUEUE_TIME) as usize).max(MIN_DATAGRAM_QUEUE)
    })
}

/// The longest a connection's datagram queue may go without emptying
/// before new datagrams are not queued.
pub const MAX_BACKLOG: Duration = Duration::from_millis(250);

/// One connection's datagram queue, as seen at each send.
#[derive(Clone, Copy, Debug, Default)]
pub struct Backlog {
    /// The most room the queue has had: what an empty one has.
    empty_space: usize,
    /// Since when (the driver's clock) it has held something at every send.
    since: Option<Duration>,
}

impl Backlog {
    /// Whether a datagram is to be queued at `now`, the queue having
    /// `space` bytes of room.
    pub fn admits(&mut self, now: Duration, space: usize) -> bool {
        self.empty_space = self.empty_space.max(space);
        if space >= self.empty_space {
            self.since = None;
            return true;
        }
        let since = *self.since.get_or_insert(now);
        now.saturating_sub(since) <= MAX_BACKLOG
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_queue_that_empties_between_sends_is_never_backlogged() {
        let mut backlog = Backlog::default();
        for k in 0..100u32 {
            let now = Duration::from_millis(33) * k;
            // Each snapshot's parts see the queue fill, and it empties before
            // the next snapshot.
            assert!(backlog.admits(now, 8000));
            assert!(backlog.admits(now, 6800));
            assert!(backlog.admits(now, 5600));
        }
    }

    #[test]
    fn a_queue_that_does_not_empty_refuses_after_the_bound_until_it_empties() {
        let mut backlog = Backlog::default();
        let at = Duration::from_millis;
        assert!(backlog.admits(at(0), 8000));
        assert!(backlog.admits(at(33), 7000), "held for the first time");
        assert!(backlog.admits(at(250), 4000), "held 217 ms");
        assert!(backlog.admits(at(283), 3000), "held exactly the bound");
        assert!(!backlog.admits(at(284), 3000), "held past the bound");
        assert!(!backlog.admits(at(900), 5000), "still never empty");
        assert!(backlog.admits(at(933), 8000), "empty again");
        assert!(backlog.admits(at(966), 7000), "and the clock starts anew");
    }
}
