//! The client's per-frame work: probes, input timing, prediction steps, and
//! the view a renderer reads.

use std::time::Duration;

use quiver_physics::DVec3;
use quiver_protocol::control::{ClientControl, Welcome};
use quiver_protocol::datagram::Input;
use quiver_scene::Scene;

use super::interpolation::{self, Interpolator, RenderedBody, RenderedParticle, Sampled};
use super::prediction::{Outcome, Predictor};
use super::timesync::TimeSync;
use super::{ClientCore, ClientPhase};

/// Most ticks one `update` steps the prediction to catch up; beyond it the
/// prediction skips ahead (after a stall) instead of spiralling.
pub const MAX_CATCH_UP: u64 = 16;
/// Probes waiting for an answer.
const MAX_PINGS: usize = 16;
/// Sent inputs kept for replay.
const MAX_SENT: usize = 256;
/// The most inputs run ahead of the newest snapshot (s): past it a stalled or
/// overloaded client would replay ever more ticks per snapshot.
pub const MAX_LEAD: f64 = 0.4;
/// How fast the input lead may grow (seconds per second); it shrinks at
/// [`interpolation::MAX_WARP`].
const LEAD_GROWTH: f64 = 0.1;
/// Extra input lead added per late input, and its ceiling (s).
const LATE_STEP: f64 = 0.004;
const MAX_LATE_EXTRA: f64 = 0.1;

/// What the player wants this frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Controls {
    /// Wanted direction on the ground (x, z; y is ignored), length <= 1.
    pub movement: [f32; 3],
    pub jump: bool,
    pub grab: bool,
}

/// The world as a renderer draws it at one local time.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct View {
    /// The server time remote bodies are shown at.
    pub render_time: f64,
    /// How far that is behind the newest arrivals (s).
    pub delay: f64,
    pub bodies: Vec<RenderedBody>,
    /// Free particles, without the own avatar.
    pub particles: Vec<RenderedParticle>,
    /// The own avatar: predicted (with its smoothed correction) or interpolated.
    pub avatar: Option<RenderedParticle>,
}

impl ClientCore {
    pub(super) fn start_playing(&mut self, welcome: &Welcome) {
        self.sync = Some(TimeSync::new(welcome.tick, welcome.dt));
        self.interpolator = Some(Interpolator::new(snapshot_spacing(
            welcome.snapshot_hz,
            welcome.dt,
        )));
        self.metrics.playing_since = Some(self.last_heard);
        self.input_tick = welcome.tick;
        self.scene_particles = Scene::from_str(&welcome.scene_source, "the server's scene")
            .and_then(|scene| scene.build())
            .ok()
            .map(|world| world.particle_count() as u32);
        if let Some(scope) = self.options.prediction {
            match Predictor::new(
                &welcome.scene_source,
                welcome.dt,
                welcome.avatar,
                welcome.avatar_spec,
                scope,
                self.scene_particles.unwrap_or(u32::MAX),
            ) {
                Ok(mut predictor) => {
                    predictor.set_smoothing(self.options.smoothing);
                    self.predictor = Some(predictor);
                }
                Err(e) => {
                    tracing::warn!("prediction off: {e}");
                    self.metrics.prediction_unavailable = Some(e.to_string());
                }
            }
        }
    }

    pub(super) fn on_new_snapshot(&mut self, now: Duration, tick: u64, time: f64) {
        if let Some(sync) = &mut self.sync {
            sync.on_snapshot(now, tick, time);
        }
        if let Some(interpolator) = &mut self.interpolator {
            interpolator.on_snapshot(now, time);
        }
        self.metrics.on_new_snapshot(now, time);
    }

    /// Part 0 of a snapshot says which input the server applied last: if it
    /// is older than the one this client sent for that tick, that input was late.
    pub(super) fn check_ack(&mut self, tick: u64, ack_input: u32) {
        if ack_input == 0 {
            return;
        }
        let late = self
            .sent
            .iter()
            .find(|i| i.tick == tick)
            .is_some_and(|i| i.sequence > ack_input);
        if late {
            self.metrics.inputs_late += 1;
            self.late_extra = (self.late_extra + LATE_STEP).min(MAX_LATE_EXTRA);
        } else {
            self.late_extra = (self.late_extra - LATE_STEP / 64.0).max(0.0);
        }
    }

    pub(super) fn reconcile(&mut self, now: Duration, tick: u64) {
        let (Some(predictor), Some(snapshot)) = (&mut self.predictor, self.snapshots.get(tick))
        else {
            return;
        };
        let dt = predictor.world().dt();
        let full_lead = (MAX_LEAD / dt).ceil() as u64 + MAX_CATCH_UP;
        self.replay_budget
            .refill(now, self.options.replay_speed, dt, full_lead);
        let Some(done) = predictor.reconcile(snapshot, self.replay_budget.allowance()) else {
            return;
        };
        match done.outcome {
            Outcome::Deferred => {
                self.metrics.reconciliations_deferred += 1;
                return;
            }
            Outcome::Confirmed => self.metrics.predictions_confirmed += 1,
            Outcome::Started | Outcome::Replayed(_) => {
                self.metrics.reconciliations += 1;
                self.metrics.ticks_replayed += done.replayed() as u64;
                self.replay_budget.spend(done.replayed() as u64);
            }
        }
        self.metrics.on_reconciled(now, done.error);
    }

    pub(super) fn pong(&mut self, now: Duration, nonce: u64) {
        let Some(at) = self.pings.iter().position(|(n, _)| *n == nonce) else {
            return;
        };
        let (_, sent) = self.pings[at];
        self.pings.drain(..=at);
        let rtt = now.saturating_sub(sent);
        self.metrics.rtt_ms.record(rtt.as_secs_f64() * 1e3);
        if let Some(sync) = &mut self.sync {
            sync.on_rtt(now, rtt);
        }
    }

    /// The frame's work at `now`: probe the round trip when due, send the
    /// inputs of every server tick that became due (with `controls`) and
    /// predict them. Call it at least at the tick rate.
    pub fn update(&mut self, now: Duration, controls: Controls) {
        let elapsed = self
            .last_update
            .map_or(0.0, |t| now.saturating_sub(t).as_secs_f64());
        self.last_update = Some(now);
        if matches!(self.phase, ClientPhase::Closed(_)) {
            return;
        }
        if now >= self.next_ping {
            self.next_ping = now + self.options.ping_interval;
            let nonce = self.next_nonce;
            self.next_nonce += 1;
            self.pings.push_back((nonce, now));
            while self.pings.len() > MAX_PINGS {
                self.pings.pop_front();
            }
            self.send_control(&ClientControl::Ping { nonce });
        }
        if self.phase != ClientPhase::Playing {
            return;
        }
        if let Some(predictor) = &mut self.predictor {
            predictor.advance_correction(elapsed);
        }
        let Some(sync) = &self.sync else { return };
        let jitter = sync.jitter(interpolation::JITTER_QUANTILE);
        if let Some(interpolator) = &mut self.interpolator {
            interpolator.adapt(now, jitter);
        }
        // Inputs must reach the server before their tick runs: the newest
        // snapshot's time plus a whole round trip (down to here, back up),
        // plus the jitter and a margin.
        let Some(arrival) = sync.arrival_time(now) else {
            return;
        };
        let wanted =
            (sync.rtt() + jitter.max(sync.dt()) + self.options.input_margin + self.late_extra)
                .min(MAX_LEAD);
        // The lead changes slowly (the predicted clock runs a little faster or
        // slower), so a new RTT or jitter figure never moves the avatar in time.
        let lead = match self.lead {
            None => wanted,
            Some(lead) => {
                let grow = elapsed * LEAD_GROWTH;
                let shrink = elapsed * interpolation::MAX_WARP;
                lead + (wanted - lead).clamp(-shrink, grow)
            }
        };
        self.lead = Some(lead);
        let exact = sync.tick_at(arrival + lead).max(0.0);
        let target = exact.floor() as u64;
        // Ticks are whole; frames are not. The avatar is shown this far past
        // its last predicted tick (extrapolated with its velocity), so its
        // motion is smooth at any frame rate.
        self.predicted_ahead = (exact - exact.floor()) * sync.dt();
        self.run_ticks(target, controls, elapsed);
    }

    /// Sends inputs up to tick `target` and steps the prediction to it.
    fn run_ticks(&mut self, target: u64, controls: Controls, elapsed: f64) {
        if target > self.input_tick + MAX_CATCH_UP {
            self.input_tick = target - 1;
        }
        while self.input_tick < target {
            let tick = self.input_tick + 1;
            if self
                .send_input(tick, controls.movement, controls.jump, controls.grab)
                .is_err()
            {
                break;
            }
            self.input_tick = tick;
        }
        let Some(predictor) = &mut self.predictor else {
            return;
        };
        if !predictor.is_started() {
            return;
        }
        if target > predictor.tick() + MAX_CATCH_UP {
            predictor.skip_to(target - 1);
        }
        // Steps beyond what this frame's time calls for (the lead grew, or
        // the prediction just started) move the avatar ahead in time: the
        // renderer keeps seeing the regular motion and the rest fades in.
        let regular = (elapsed / predictor.world().dt()).ceil() as u64 + 1;
        let mut stepped = 0u64;
        let mut regular_position = None;
        while predictor.tick() < target {
            let tick = predictor.tick() + 1;
            let input = self
                .sent
                .iter()
                .find(|i| i.tick == tick)
                .copied()
                .unwrap_or(Input {
                    sequence: 0,
                    tick,
                    movement: controls.movement,
                    jump: controls.jump,
                    grab: controls.grab,
                });
            predictor.step(input);
            stepped += 1;
            if stepped == regular {
                regular_position = Some(predictor.position());
            }
        }
        if let Some(at) = regular_position.filter(|_| stepped > regular) {
            predictor.absorb_jump(at - predictor.position());
        }
    }

    /// Files a sent input for replay.
    pub(super) fn remember_sent(&mut self, input: Input) {
        self.sent.push_back(input);
        while self.sent.len() > MAX_SENT {
            self.sent.pop_front();
        }
    }

    /// How far ahead of the newest snapshot inputs are sent and the avatar
    /// predicted (s): a round trip, the jitter and a margin.
    pub fn input_lead(&self) -> Option<f64> {
        self.lead
    }

    /// The server time remote state is shown at, for local time `now`.
    pub fn render_time(&self, now: Duration) -> Option<f64> {
        let arrival = self.sync.as_ref()?.arrival_time(now)?;
        Some(arrival - self.interpolator.as_ref().map_or(0.0, Interpolator::delay))
    }

    /// The interpolation delay (s), once playing.
    pub fn interpolation_delay(&self) -> Option<f64> {
        self.interpolator.as_ref().map(Interpolator::delay)
    }

    pub fn time_sync(&self) -> Option<&TimeSync> {
        self.sync.as_ref()
    }

    pub fn predictor(&self) -> Option<&Predictor> {
        self.predictor.as_ref()
    }

    /// The server's particle index of this player's avatar.
    pub fn avatar_index(&self) -> Option<u32> {
        self.welcome.as_ref().map(|w| w.avatar)
    }

    /// The own avatar as shown at `now`: predicted when prediction runs,
    /// else interpolated like everything else.
    pub fn avatar_view(&self, now: Duration) -> Option<RenderedParticle> {
        let index = self.avatar_index()?;
        if let Some(p) = self.predictor.as_ref().filter(|p| p.is_started()) {
            let ahead = if p.tick() >= self.input_tick {
                self.predicted_ahead
            } else {
                0.0
            };
            return Some(RenderedParticle {
                index,
                position: p.visible_position() + p.velocity() * ahead,
                velocity: p.velocity(),
                sampled: Sampled::Predicted,
            });
        }
        interpolation::particle_at(&self.snapshots, self.render_time(now)?, index)
    }

    /// Free particle `index` (not the own avatar) as shown at `now`.
    pub fn particle_view(&self, now: Duration, index: u32) -> Option<RenderedParticle> {
        interpolation::particle_at(&self.snapshots, self.render_time(now)?, index)
    }

    /// Rigid body `id` as shown at `now`.
    pub fn body_view(&self, now: Duration, id: u32) -> Option<RenderedBody> {
        interpolation::body_at(&self.snapshots, self.render_time(now)?, id)
    }

    /// Everything as shown at `now`.
    pub fn view(&self, now: Duration) -> View {
        let Some(render_time) = self.render_time(now) else {
            return View::default();
        };
        let own = self.avatar_index();
        View {
            render_time,
            delay: self.interpolation_delay().unwrap_or(0.0),
            bodies: interpolation::bodies_at(&self.snapshots, render_time),
            particles: interpolation::particles_at(&self.snapshots, render_time)
                .into_iter()
                .filter(|p| Some(p.index) != own)
                .collect(),
            avatar: self.avatar_view(now),
        }
    }

    /// Positions of the other players' avatars in the newest snapshot
    /// (particles past the scene's own).
    pub fn other_avatars(&self) -> Vec<(u32, DVec3)> {
        let (Some(welcome), Some(newest), Some(first_avatar)) = (
            self.welcome.as_ref(),
            self.snapshots.newest(),
            self.scene_particles,
        ) else {
            return Vec::new();
        };
        newest
            .particles
            .values()
            .filter(|p| p.index >= first_avatar && p.index != welcome.avatar)
            .map(|p| {
                (
                    p.index,
                    quiver_protocol::snapshot::quantize::position_from(p.position),
                )
            })
            .collect()
    }
}

/// Server time between snapshots: the snapshot period, rounded up to whole ticks.
pub fn snapshot_spacing(snapshot_hz: u32, dt: f64) -> f64 {
    if snapshot_hz == 0 || dt <= 0.0 {
        return 1.0 / 30.0;
    }
    let ticks = (1.0 / f64::from(snapshot_hz) / dt - 1e-9).ceil().max(1.0);
    ticks * dt
}

#[cfg(test)]
mod tests {
    use super::snapshot_spacing;

    #[test]
    fn spacing_rounds_up_to_ticks() {
        assert!((snapshot_spacing(30, 1.0 / 60.0) - 1.0 / 30.0).abs() < 1e-12);
        assert!((snapshot_spacing(25, 1.0 / 60.0) - 3.0 / 60.0).abs() < 1e-12);
        assert!((snapshot_spacing(60, 1.0 / 30.0) - 1.0 / 30.0).abs() < 1e-12);
    }
}
