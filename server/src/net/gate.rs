//! Who gets a handshake. Every QUIC Initial that would open a connection
//! passes the [`Gate`] first, in this order:
//!
//! 1. an address not yet validated is sent a QUIC Retry ([`RetryPolicy`]):
//!    a Retry costs the server no state and fewer bytes than the Initial it
//!    answers, so a spoofed or never-answering source gets nothing to
//!    amplify and holds nothing;
//! 2. a source with [`GateLimits::per_source`] connections already being set
//!    up is refused, so one host cannot take the room meant for everyone;
//! 3. a server with [`GateLimits::setting_up`] connections being set up is
//!    refused.
//!
//! "Being set up" lasts from the accepted Initial to the `Welcome` (or the
//! end of the connection): a [`SetupSlot`] is held that long and no longer,
//! so half-open connections never count against players' slots; players are
//! bounded by the core's `max_clients` alone. The connection task and the
//! core share one deadline ([`SETUP_TIMEOUT`]) from the accepted Initial to
//! the `Welcome`, covering the handshake, the control stream and `Hello`.
//!
//! The gate decides from the remote address and two facts quinn knows about
//! the Initial (whether its address is validated, whether a Retry may be
//! sent), so its rules are tested without sockets.

use std::collections::HashMap;
use std::net::{IpAddr, Ipv6Addr, SocketAddr};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

/// From the accepted Initial to the `Welcome`: the handshake, the control
/// stream and `Hello` together.
pub const SETUP_TIMEOUT: Duration = Duration::from_secs(5);

/// When to answer an unvalidated Initial with a QUIC Retry.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RetryPolicy {
    /// Every new address: one round trip more per join, no amplification
    /// and no state for an unanswered Initial.
    #[default]
    Always,
    /// Only while [`GateLimits::pressure`] connections or more are being set
    /// up: joins save a round trip when calm, at the cost of quinn's first
    /// flight (over 3x an Initial) to anyone who asks.
    UnderPressure,
}

/// How many connections may be set up at once.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GateLimits {
    pub retry: RetryPolicy,
    /// From one source (an IPv4 address, an IPv6 /64).
    pub per_source: usize,
    /// From everyone together.
    pub setting_up: usize,
    /// Connections being set up from which [`RetryPolicy::UnderPressure`]
    /// sends Retries.
    pub pressure: usize,
}

impl Default for GateLimits {
    /// Eight joins at once from one address (a household or a LAN party
    /// behind one NAT), 256 from everyone: a second's worth of a busy
    /// server's joins, each finished or timed out within [`SETUP_TIMEOUT`].
    /// A load test is one address too: `quiver-client load` sets up eight
    /// bots at a time (its `swarm::SETTING_UP`), so this limit paces its
    /// ramp instead of refusing it, and stays what stops a pre-auth flood.
    fn default() -> Self {
        Self {
            retry: RetryPolicy::Always,
            per_source: 8,
            setting_up: 256,
            pressure: 16,
        }
    }
}

/// What to do with an Initial.
#[derive(Debug)]
pub enum Verdict {
    Retry,
    Accept(SetupSlot),
    Refuse(Refused),
}

/// Why an Initial was refused; the text goes to the log.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Refused {
    #[error("{0} connections from this source are being set up")]
    Source(usize),
    #[error("{0} connections are being set up")]
    Full(usize),
}

/// What the gate did so far, for `status`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GateCounters {
    pub retries: u64,
    pub refused_source: u64,
    pub refused_full: u64,
    /// Connections being set up now.
    pub setting_up: usize,
}

impl GateCounters {
    /// `name=value` pairs in the style of the core's counters.
    pub fn named(&self) -> [(&'static str, u64); 4] {
        [
            ("quic_retries", self.retries),
            ("setup_refused_source", self.refused_source),
            ("setup_refused_full", self.refused_full),
            ("setting_up", self.setting_up as u64),
        ]
    }
}

#[derive(Debug, Default)]
struct Book {
    by_source: HashMap<IpAddr, usize>,
    counters: GateCounters,
}

/// The gate: cheap to clone, shared by the accept loop and the slots.
#[derive(Clone, Debug)]
pub struct Gate {
    limits: GateLimits,
    book: Arc<Mutex<Book>>,
}

/// One connection being set up; dropping it frees its place.
#[derive(Debug)]
pub struct SetupSlot {
    source: IpAddr,
    book: Arc<Mutex<Book>>,
}

/// The source an address counts against: IPv4 addresses one by one (IPv4
/// seen through a dual-stack socket included), IPv6 by /64, the block one
/// host is usually given.
pub fn source_of(addr: SocketAddr) -> IpAddr {
    match addr.ip() {
        IpAddr::V6(v6) => match v6.to_ipv4_mapped() {
            Some(v4) => IpAddr::V4(v4),
            None => {
                let s = v6.segments();
                IpAddr::V6(Ipv6Addr::new(s[0], s[1], s[2], s[3], 0, 0, 0, 0))
            }
        },
        v4 => v4,
    }
}

impl Gate {
    pub fn new(limits: GateLimits) -> Self {
        Self {
            limits,
            book: Arc::new(Mutex::new(Book::default())),
        }
    }

    /// The verdict on an Initial from `remote`; `validated` and `may_retry`
    /// as quinn's `Incoming` says.
    pub fn judge(&self, remote: SocketAddr, validated: bool, may_retry: bool) -> Verdict {
        let mut book = self.book.lock().unwrap_or_else(PoisonError::into_inner);
        let setting_up = book.counters.setting_up;
        let retry = match self.limits.retry {
            RetryPolicy::Always => true,
            RetryPolicy::UnderPressure => setting_up >= self.limits.pressure,
        };
        if retry && !validated && may_retry {
            book.counters.retries += 1;
            return Verdict::Retry;
        }
        let source = source_of(remote);
        let from_source = book.by_source.get(&source).copied().unwrap_or(0);
        if from_source >= self.limits.per_source {
            book.counters.refused_source += 1;
            return Verdict::Refuse(Refused::Source(from_source));
        }
        if setting_up >= self.limits.setting_up {
            book.counters.refused_full += 1;
            return Verdict::Refuse(Refused::Full(setting_up));
        }
        *book.by_source.entry(source).or_insert(0) += 1;
        book.counters.setting_up += 1;
        Verdict::Accept(SetupSlot {
            source,
            book: Arc::clone(&self.book),
        })
    }

    pub fn counters(&self) -> GateCounters {
        self.book
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .counters
    }
}

impl Drop for SetupSlot {
    fn drop(&mut self) {
        let mut book = self.book.lock().unwrap_or_else(PoisonError::into_inner);
        book.counters.setting_up = book.counters.setting_up.saturating_sub(1);
        if let Some(n) = book.by_source.get_mut(&self.source) {
            *n = n.saturating_sub(1);
            if *n == 0 {
                book.by_source.remove(&self.source);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(ip: &str) -> SocketAddr {
        SocketAddr::new(ip.parse().expect("an address"), 5000)
    }

    fn accepted(verdict: Verdict) -> SetupSlot {
        match verdict {
            Verdict::Accept(slot) => slot,
            other => panic!("not accepted: {other:?}"),
        }
    }

    #[test]
    fn an_unvalidated_address_is_sent_a_retry_and_holds_nothing() {
        let gate = Gate::new(GateLimits::default());
        for _ in 0..1000 {
            assert!(matches!(
                gate.judge(at("10.0.0.1"), false, true),
                Verdict::Retry
            ));
        }
        let c = gate.counters();
        assert_eq!((c.retries, c.setting_up), (1000, 0));
        // A client that answered the Retry carries a validated address.
        let _slot = accepted(gate.judge(at("10.0.0.1"), true, false));
        assert_eq!(gate.counters().setting_up, 1);
    }

    #[test]
    fn one_source_is_held_to_its_share_and_others_still_get_in() {
        let limits = GateLimits {
            per_source: 3,
            setting_up: 5,
            ..GateLimits::default()
        };
        let gate = Gate::new(limits);
        let flood: Vec<SetupSlot> = (0..3)
            .map(|_| accepted(gate.judge(at("10.0.0.1"), true, false)))
            .collect();
        assert!(matches!(
            gate.judge(at("10.0.0.1"), true, false),
            Verdict::Refuse(Refused::Source(3))
        ));
        // Another port of the same host, or the same host over IPv4-mapped IPv6.
        assert!(matches!(
            gate.judge(at("::ffff:10.0.0.1"), true, false),
            Verdict::Refuse(Refused::Source(3))
        ));
        let a = accepted(gate.judge(at("10.0.0.2"), true, false));
        let b = accepted(gate.judge(at("2001:db8::1"), true, false));
        // The same /64 is the same source; the room is full for anyone else.
        assert!(matches!(
            gate.judge(at("2001:db8::2"), true, false),
            Verdict::Refuse(Refused::Full(5))
        ));
        drop(flood);
        drop((a, b));
        let c = gate.counters();
        assert_eq!((c.setting_up, c.refused_source, c.refused_full), (0, 2, 1));
        let _again = accepted(gate.judge(at("10.0.0.1"), true, false));
    }

    #[test]
    fn under_pressure_retries_start_at_the_threshold() {
        let limits = GateLimits {
            retry: RetryPolicy::UnderPressure,
            pressure: 2,
            ..GateLimits::default()
        };
        let gate = Gate::new(limits);
        let first = accepted(gate.judge(at("10.0.0.1"), false, true));
        let second = accepted(gate.judge(at("10.0.0.2"), false, true));
        assert!(matches!(
            gate.judge(at("10.0.0.3"), false, true),
            Verdict::Retry
        ));
        // A Retry is never sent twice (quinn says when it may not be).
        let _third = accepted(gate.judge(at("10.0.0.3"), false, false));
        drop((first, second));
    }

    #[test]
    fn sources_are_ipv4_addresses_and_ipv6_prefixes() {
        assert_eq!(source_of(at("::ffff:1.2.3.4")), at("1.2.3.4").ip());
        assert_eq!(
            source_of(at("2001:db8:1:2:3:4:5:6")),
            at("2001:db8:1:2::").ip()
        );
        assert_eq!(source_of(at("127.0.0.9")), at("127.0.0.9").ip());
    }
}
