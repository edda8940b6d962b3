//! The tick loop: fixed steps as time allows, inputs at the tick they name,
//! snapshots at the snapshot rate, idle sessions dropped, the tick rate adapted
//! to load.

use std::sync::Arc;
use std::time::Duration;

use bytes::Bytes;

use quiver_protocol::control::ServerControl;
use quiver_protocol::datagram::{EncodedSnapshot, SnapshotBody};

use quiver_protocol::avatar;

use super::avatars::AvatarPool;
use super::session::{ClientId, Phase};
use super::{ServerCore, Transmit};

/// Ticks in the window the adaptive tick rate judges.
const LOAD_WINDOW: usize = 60;

impl ServerCore {
    /// Runs the steps due at `now` and queues what they produce. Returns the
    /// number of steps run (the driver times the call and reports it with
    /// [`ServerCore::record_tick_time`]).
    pub fn tick(&mut self, now: Duration) -> u32 {
        self.expire_idle(now);
        self.expire_unwelcomed(now);
        let steps = self.clock.due(now, self.config.max_catch_up);
        for _ in 0..steps {
            self.step_once();
        }
        if now.saturating_sub(self.last_stats) >= self.config.stats_interval {
            self.last_stats = now;
            self.send_stats();
        }
        steps
    }

    /// Runs exactly one step now, regardless of time (tests and benchmarks).
    pub fn step_once(&mut self) {
        let tick = self.tick + 1;
        let spec = &self.config.avatar.spec;
        let pool: &AvatarPool = &self.avatars;
        let grabbable = |p| !pool.is_avatar(p);
        let grab = |world: &quiver_physics::World, id| {
            avatar::nearest_grabbable(world, id, spec, &grabbable)
        };
        for session in self
            .sessions
            .values_mut()
            .filter(|s| s.phase == Phase::Playing)
        {
            let (Some(avatar), Some(input)) = (session.avatar, session.input_for(tick)) else {
                continue;
            };
            // The avatar and every value in the input were checked on arrival;
            // the world refuses nothing here, but a refusal only skips this input.
            if avatar::apply_input(
                &mut self.world,
                avatar,
                &input,
                &mut session.control,
                spec,
                &grab,
            )
            .is_ok()
            {
                self.counters.inputs_applied += 1;
            }
        }
        self.world.step();
        self.tick = tick;
        self.counters.ticks += 1;
        if self.world.time() + 1e-9 >= self.next_snapshot_time {
            self.next_snapshot_time = self.world.time() + 1.0 / f64::from(self.config.snapshot_hz);
            self.send_snapshot();
        }
    }

    /// Captures the world and queues a snapshot for every playing client, as
    /// a delta against the newest snapshot it acknowledged (if still held) or
    /// in full; the capture joins the ring of baselines.
    fn send_snapshot(&mut self) {
        let state = Arc::new(self.layout.capture(&self.world));
        if self.config.selective_snapshots() {
            self.send_selected(&state);
        } else {
            self.send_shared(&state);
        }
        self.ring.push(self.tick, state);
    }

    /// Without a budget or an interest radius: every client gets the whole
    /// world, and clients with the same baseline share one encoding.
    fn send_shared(&mut self, state: &SnapshotBody) {
        let tick = self.tick;
        let time = self.world.time();
        let mut encoded: Vec<(usize, u64, EncodedSnapshot, Vec<Bytes>)> = Vec::new();
        for session in self
            .sessions
            .values_mut()
            .filter(|s| s.phase == Phase::Playing)
        {
            let size = session.max_datagram;
            // Clients with the same baseline and datagram size share one
            // encoding; its parts after the first are byte-identical for all
            // of them (the ack travels in part 0), sent as views of one buffer.
            let baseline = self
                .ring
                .get(session.ack_snapshot_tick)
                .map(|b| (session.ack_snapshot_tick, b));
            let baseline_tick = baseline.map_or(0, |(t, _)| t);
            let index = match encoded
                .iter()
                .position(|(s, b, _, _)| *s == size && *b == baseline_tick)
            {
                Some(i) => i,
                None => {
                    let Ok(snapshot) = EncodedSnapshot::encode(
                        tick,
                        time,
                        state,
                        baseline.map(|(t, b)| (t, &**b)),
                        size,
                    ) else {
                        self.counters.snapshots_unencodable += 1;
                        continue;
                    };
                    let common = (1..snapshot.parts.len())
                        .filter_map(|part| snapshot.datagram(part, 0).ok())
                        .map(Bytes::from)
                        .collect();
                    encoded.push((size, baseline_tick, snapshot, common));
                    encoded.len() - 1
                }
            };
            let (_, _, snapshot, common) = &encoded[index];
            if let Ok(first) = snapshot.datagram(0, session.last_applied) {
                self.outbox.push_back(Transmit::Datagram {
                    client: session.id,
                    bytes: Bytes::from(first),
                });
                self.counters.snapshot_datagrams += 1;
            }
            for bytes in common {
                self.outbox.push_back(Transmit::Datagram {
                    client: session.id,
                    bytes: bytes.clone(),
                });
                self.counters.snapshot_datagrams += 1;
            }
        }
    }

    fn expire_idle(&mut self, now: Duration) {
        let timeout = self.config.idle_timeout;
        let idle: Vec<ClientId> = self
            .sessions
            .values()
            .filter(|s| now.saturating_sub(s.last_heard) > timeout)
            .map(|s| s.id)
            .collect();
        for client in idle {
            self.counters.timeouts += 1;
            self.kick(
                client,
                &format!("no traffic for {} s", timeout.as_secs_f64()),
            );
        }
    }

    fn send_stats(&mut self) {
        let message = ServerControl::Stats {
            tick_ms_p50: self.tick_ms.quantile(0.5),
            tick_ms_p99: self.tick_ms.quantile(0.99),
            clients: self.players() as u32,
        };
        self.tick_ms.clear();
        let playing: Vec<ClientId> = self
            .sessions
            .values()
            .filter(|s| s.phase == Phase::Playing)
            .map(|s| s.id)
            .collect();
        for client in playing {
            self.send_control(client, &message);
        }
    }

    /// Reports how long the last `tick` call took for the steps it ran. With
    /// `adaptive_tick_rate`, a window whose 90th percentile is over 90% of the
    /// step's budget lowers the rate by a quarter (not below `min_tick_hz`), and
    /// three calm windows in a row (under 40% of the next rate's budget) raise it
    /// back toward the configured rate.
    pub fn record_tick_time(&mut self, elapsed: Duration, steps: u32) {
        if steps == 0 {
            return;
        }
        let per_step = elapsed.as_secs_f64() * 1e3 / f64::from(steps);
        for _ in 0..steps {
            self.tick_ms.record(per_step);
            self.tick_ms_total.record(per_step);
            self.recent_tick_ms.push_back(per_step);
        }
        if !self.config.adaptive_tick_rate || self.recent_tick_ms.len() < LOAD_WINDOW {
            return;
        }
        let mut window: Vec<f64> = self.recent_tick_ms.drain(..).collect();
        window.sort_by(f64::total_cmp);
        let p90 = window[window.len() * 9 / 10];
        let budget_ms = 1e3 / f64::from(self.tick_hz);
        if p90 > 0.9 * budget_ms && self.tick_hz > self.config.min_tick_hz {
            self.calm_windows = 0;
            let lower = (self.tick_hz * 3 / 4).max(self.config.min_tick_hz);
            let _ = self.change_tick_rate(lower);
        } else if self.tick_hz < self.config.tick_hz {
            let higher = (self.tick_hz * 4 / 3 + 1).min(self.config.tick_hz);
            if p90 < 0.4 * 1e3 / f64::from(higher) {
                self.calm_windows += 1;
                if self.calm_windows >= 3 {
                    self.calm_windows = 0;
                    let _ = self.change_tick_rate(higher);
                }
            } else {
                self.calm_windows = 0;
            }
        }
    }
}
