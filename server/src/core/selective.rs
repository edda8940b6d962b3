//! Snapshots chosen per client (under `client_kbps` or `interest_radius`):
//! each client gets the entities its priority accumulator picks
//! ([`super::priority`]), as a delta against the subset it acknowledged.

use bytes::Bytes;

use quiver_protocol::datagram::{EncodedSnapshot, SnapshotBody};
use quiver_protocol::snapshot::codec;

use super::interest::InterestGrid;
use super::priority::{Focus, Visit};
use super::session::Phase;
use super::{ServerCore, Transmit};

/// Bits of a snapshot datagram besides its entities (bincode header, the
/// part's bounds and section headers), kept out of the entities' budget.
const OVERHEAD_BITS: f64 = 320.0;

impl ServerCore {
    /// Queues each playing client its own choice of `state`, every snapshot:
    /// what fits the client's budget this period, and always its own avatar
    /// (so its clock, acks and prediction never wait). A snapshot that came
    /// out larger than estimated leaves a debt that the next ones repay by
    /// carrying less.
    pub(super) fn send_selected(&mut self, state: &SnapshotBody) {
        let tick = self.tick;
        let time = self.world.time();
        let allowance = self.config.snapshot_budget_bits();
        let interest_radius = self.config.interest_radius;
        let grid = (interest_radius > 0.0)
            .then(|| InterestGrid::new(state, interest_radius, self.ring.sequence()));
        let bounds = codec::bounds_of(state);
        for session in self
            .sessions
            .values_mut()
            .filter(|s| s.phase == Phase::Playing)
        {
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
                    .map(|i| {
                        let p = &state.particles[i];
                        (
                            index,
                            quiver_protocol::snapshot::quantize::position_from(p.position),
                        )
                    })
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
                tick,
                time,
                &chosen,
                session.view.baseline(),
                session.max_datagram,
            ) else {
                self.counters.snapshots_unencodable += 1;
                continue;
            };
            if allowance.is_some() {
                session.budget_bits -= (snapshot.total_len() * 8) as f64;
            }
            for part in 0..snapshot.parts.len() {
                if let Ok(bytes) = snapshot.datagram(part, session.last_applied) {
                    self.outbox.push_back(Transmit::Datagram {
                        client: session.id,
                        bytes: Bytes::from(bytes),
                    });
                    self.counters.snapshot_datagrams += 1;
                }
            }
            session.view.record_sent(tick, chosen);
        }
    }
}
