//! The table of sessions: every open connection by its [`ClientId`], the
//! next id to hand out, and the questions the core asks of all of them
//! (who is playing, who went quiet, who never said `Hello`). A `BTreeMap`
//! so that every walk over the sessions runs in id order, which keeps the
//! order of everything the core queues repeatable.

use std::collections::BTreeMap;
use std::time::Duration;

use super::limits::RateLimits;
use super::session::{ClientId, Phase, Session};

#[derive(Debug)]
pub struct Sessions {
    by_id: BTreeMap<ClientId, Session>,
    next_id: ClientId,
}

impl Default for Sessions {
    fn default() -> Self {
        Self {
            by_id: BTreeMap::new(),
            next_id: 1,
        }
    }
}

impl Sessions {
    /// A session for a new connection; its id (never 0, reused only after
    /// the ids wrap around).
    pub fn open(&mut self, now: Duration, max_datagram: usize, limits: RateLimits) -> ClientId {
        let id = self.next_id;
        self.next_id = self.next_id.wrapping_add(1).max(1);
        self.by_id
            .insert(id, Session::new(id, now, max_datagram, limits));
        id
    }

    pub fn get(&self, id: ClientId) -> Option<&Session> {
        self.by_id.get(&id)
    }

    pub fn get_mut(&mut self, id: ClientId) -> Option<&mut Session> {
        self.by_id.get_mut(&id)
    }

    pub fn remove(&mut self, id: ClientId) -> Option<Session> {
        self.by_id.remove(&id)
    }

    pub fn contains(&self, id: ClientId) -> bool {
        self.by_id.contains_key(&id)
    }

    /// Every session's id, in order.
    pub fn ids(&self) -> impl Iterator<Item = ClientId> + '_ {
        self.by_id.keys().copied()
    }

    /// The welcomed sessions (each with an avatar), in id order.
    pub fn playing(&self) -> impl Iterator<Item = &Session> {
        self.by_id.values().filter(|s| s.phase == Phase::Playing)
    }

    pub fn playing_mut(&mut self) -> impl Iterator<Item = &mut Session> {
        self.by_id
            .values_mut()
            .filter(|s| s.phase == Phase::Playing)
    }

    pub fn players(&self) -> usize {
        self.playing().count()
    }

    /// Sessions not heard from for more than `timeout` at `now`.
    pub fn silent(&self, now: Duration, timeout: Duration) -> Vec<ClientId> {
        self.by_id
            .values()
            .filter(|s| now.saturating_sub(s.last_heard) > timeout)
            .map(|s| s.id)
            .collect()
    }

    /// Marks the sessions not heard from for more than `after` at `now` as
    /// quiet ([`Session::quiet`]), and the others as not.
    pub fn note_quiet(&mut self, now: Duration, after: Duration) {
        for session in self.by_id.values_mut() {
            session.quiet = now.saturating_sub(session.last_heard) > after;
        }
    }

    /// Connections still without a `Welcome` more than `timeout` after they
    /// opened.
    pub fn unwelcomed(&self, now: Duration, timeout: Duration) -> Vec<ClientId> {
        self.by_id
            .values()
            .filter(|s| s.phase == Phase::Connecting)
            .filter(|s| now.saturating_sub(s.connected_at) > timeout)
            .map(|s| s.id)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn playing_is_the_welcomed_sessions_and_quiet_ones_are_found() {
        let mut sessions = Sessions::default();
        let limits = RateLimits::default();
        let a = sessions.open(Duration::ZERO, 1200, limits);
        let b = sessions.open(Duration::from_secs(3), 1200, limits);
        assert_eq!((a, b), (1, 2));
        if let Some(s) = sessions.get_mut(b) {
            s.phase = Phase::Playing;
        }
        let playing: Vec<ClientId> = sessions.playing().map(|s| s.id).collect();
        assert_eq!(playing, vec![b]);
        assert_eq!(sessions.players(), 1);
        let timeout = Duration::from_secs(5);
        assert_eq!(sessions.silent(Duration::from_secs(6), timeout), vec![a]);
        assert_eq!(
            sessions.unwelcomed(Duration::from_secs(9), timeout),
            vec![a]
        );
        assert!(sessions.remove(a).is_some());
        assert_eq!(sessions.ids().collect::<Vec<_>>(), vec![b]);
    }
}
