//! Snapshots chosen per client (under `client_kbps` or `interest_radius`):
//! each client gets the entities its priority accumulator picks
//! ([`super::priority`]), as a delta against the subset it acknowledged.

use bytes::Bytes;

use quiver_protocol::datagram::EncodedSnapshot;
use quiver_protocol::snapshot::{codec, quantize};

use super::config::ServerConfig;
use super::interest::InterestGrid;
use super::outbox::Outbox;
use super::priority::{Focus, Visit};
use super::sessions::Sessions;
use super::snapshot::{Capture, Sent};

/// Bits of a snapshot datagram besides its entities (bincode header, the
/// part's bounds and section headers), kept out of the entities' budget.
const OVERHEAD_BITS: f64 = 320.0;

/// Queues each playing client its own choice of `capture` (snapshot number
/// `sequence`): what fits the client's budget this period, and always its
/// own avatar (so its clock, acks and prediction never wait). A snapshot
/// that came out larger than estimated leaves a debt that the next ones
/// repay by carrying less.
pub fn send(
    capture: Capture<'_>,
    sequence: u64,
    config: &ServerConfig,
    sessions: &mut Sessions,
    outbox: &mut Outbox,
) -> Sent {
    let state = capture.state;
    let allowance = config.snapshot_budget_bits();
    let interest_radius = config.interest_radius;
    let grid = (interest_radius > 0.0).then(|| InterestGrid::new(state, interest_radius, sequence));
    let bounds = codec::bounds_of(state);
    let mut sent = Sent::default();
    for session in sessions.playing_mut() {
        let budget = allowance.map(|bits| {
            session.budget_bits = (session.budget_bits + bits).min(bits);
            (session.budget_bits - OVERHEAD_BITS).max(0.0)
        });
        session.view.acknowledge(session.ack_snapshot_tick);
        let avatar = session.avatar.and_then(|id| {
            let index = id.0;
            state
                .particles
                .binary_search_by_key(&index, |p| p.index)
                .ok()
                .map(|i| (index, quantize::position_from(state.particles[i].position)))
        });
        let focus = Focus {
            avatar,
            interest_radius,
        };
        let near;
        let visit = match (&grid, avatar) {
            (Some(grid), Some((_, centre))) => {
                near = grid.near(centre, state.bodies.len());
                Visit::Near {
                    near: &near,
                    slice: grid.slice(),
                }
            }
            _ => Visit::All,
        };
        let chosen = session.view.select(state, &bounds, &focus, visit, budget);
        let Ok(snapshot) = EncodedSnapshot::encode(
            capture.tick,
            capture.time,
            &chosen,
            session.view.baseline(),
            session.max_datagram,
        ) else {
            sent.unencodable += 1;
            continue;
        };
        if allowance.is_some() {
            session.budget_bits -= (snapshot.total_len() * 8) as f64;
        }
        for part in 0..snapshot.parts.len() {
            if let Ok(bytes) = snapshot.datagram(part, session.last_applied) {
                outbox.datagram(session.id, Bytes::from(bytes));
                sent.datagrams += 1;
            }
        }
        session.view.record_sent(capture.tick, chosen);
    }
    sent
}
