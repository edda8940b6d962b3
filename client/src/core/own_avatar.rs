//! The own avatar, predicted: the prediction world ([`Predictor`]) and the
//! budget of replays it may do ([`ReplayBudget`]). Each frame it steps to
//! the tick inputs were sent up to, with the input sent for each tick; each
//! new snapshot reconciles it with the server, within the budget; a
//! renderer is shown its smoothed position, a fraction of a tick ahead.

use std::time::Duration;

use quiver_protocol::datagram::Input;

use super::interpolation::{RenderedParticle, Sampled};
use super::lead::{InputLead, MAX_CATCH_UP, MAX_LEAD};
use super::metrics::ClientMetrics;
use super::prediction::{Outcome, Predictor};
use super::replay_budget::ReplayBudget;
use super::snapshots::ReceivedSnapshot;
use super::update::Controls;

#[derive(Debug)]
pub struct OwnAvatar {
    predictor: Predictor,
    /// How many ticks reconciliations may still replay.
    replay_budget: ReplayBudget,
}

impl OwnAvatar {
    pub fn new(predictor: Predictor) -> Self {
        Self {
            predictor,
            replay_budget: ReplayBudget::default(),
        }
    }

    pub fn predictor(&self) -> &Predictor {
        &self.predictor
    }

    /// The server changed its step.
    pub fn set_dt(&mut self, dt: f64) {
        self.predictor.set_dt(dt);
    }

    /// Bleeds the visible correction off over `elapsed` seconds.
    pub fn advance_correction(&mut self, elapsed: f64) {
        self.predictor.advance_correction(elapsed);
    }

    /// Reconciles with `snapshot` (arrived at `now`) if the replay it needs
    /// fits the budget, refilled at `replay_speed`; the outcome goes into
    /// `metrics`.
    pub fn reconcile(
        &mut self,
        now: Duration,
        snapshot: &ReceivedSnapshot,
        replay_speed: f64,
        metrics: &mut ClientMetrics,
    ) {
        let dt = self.predictor.world().dt();
        let full_lead = (MAX_LEAD / dt).ceil() as u64 + MAX_CATCH_UP;
        self.replay_budget.refill(now, replay_speed, dt, full_lead);
        let Some(done) = self
            .predictor
            .reconcile(snapshot, self.replay_budget.allowance())
        else {
            return;
        };
        match done.outcome {
            Outcome::Deferred => {
                metrics.reconciliations_deferred += 1;
                return;
            }
            Outcome::Confirmed => metrics.predictions_confirmed += 1,
            Outcome::Started | Outcome::Replayed(_) => {
                metrics.reconciliations += 1;
                metrics.ticks_replayed += done.replayed() as u64;
                self.replay_budget.spend(done.replayed() as u64);
            }
        }
        metrics.on_reconciled(now, done.error);
    }

    /// Steps the prediction to tick `target` with the inputs sent (or this
    /// frame's `controls` for a tick without one), `elapsed` after the last
    /// frame.
    pub fn step_to(&mut self, target: u64, controls: Controls, elapsed: f64, inputs: &InputLead) {
        let predictor = &mut self.predictor;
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
            let input = inputs.input_for(tick).unwrap_or(Input {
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

    /// The avatar (server particle `index`) as shown, once the prediction
    /// has started: with its smoothed correction, extrapolated the frame's
    /// fraction of a tick ahead.
    pub fn shown(&self, index: u32, inputs: &InputLead) -> Option<RenderedParticle> {
        let p = &self.predictor;
        if !p.is_started() {
            return None;
        }
        let ahead = inputs.shown_ahead(p.tick());
        Some(RenderedParticle {
            index,
            position: p.visible_position() + p.velocity() * ahead,
            velocity: p.velocity(),
            sampled: Sampled::Predicted,
        })
    }
}
