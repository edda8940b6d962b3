//! Netcode quality, measured in the in-memory harness where the ground truth
//! is known: the server core and client cores in one process, over simulated
//! links, with wandering bots. For one observed client it measures
//!
//! - the error of interpolated remote bodies and particles against the
//!   server's true state at the rendered time (RMS and max), over all of
//!   them and over those within the server's interest radius of the
//!   observer's avatar (the rest are sent rarely, by design);
//! - the error of the predicted avatar as shown, against the server's state at
//!   the tick it was predicted for;
//! - the largest visible correction in one frame, and the interpolation delay.

use std::collections::{BTreeMap, VecDeque};
use std::time::Duration;

use quiver_client::bot::{Behaviour, Brain};
use quiver_client::core::{ClientOptions, PredictionScope};
use quiver_physics::DVec3;
use quiver_server::core::ServerConfig;

use crate::harness::{Harness, playground_server};
use crate::link::LinkConfig;

/// One measurement's set-up.
#[derive(Clone, Copy, Debug)]
pub struct QualityConfig {
    pub rtt: Duration,
    pub jitter: Duration,
    pub loss: f64,
    /// Clients in the world (all wander); client 0 is observed.
    pub clients: usize,
    pub seconds: f64,
    /// Time before errors count (joining, first snapshots, delay settling).
    pub warm_up: f64,
    pub seed: u64,
    pub prediction: PredictionScope,
}

impl Default for QualityConfig {
    fn default() -> Self {
        Self {
            rtt: Duration::from_millis(100),
            jitter: Duration::from_millis(20),
            loss: 0.05,
            clients: 6,
            seconds: 12.0,
            warm_up: 3.0,
            seed: 7,
            prediction: PredictionScope::Scene,
        }
    }
}

/// What was measured.
#[derive(Clone, Debug, Default)]
pub struct Quality {
    pub interpolation_rms_m: f64,
    pub interpolation_max_m: f64,
    pub interpolated_samples: usize,
    /// The same over what was within the interest radius of the observer's
    /// avatar (both where the server had them at the rendered time).
    pub near_interpolation_rms_m: f64,
    pub near_interpolation_max_m: f64,
    pub near_samples: usize,
    pub predicted_rms_m: f64,
    pub predicted_max_m: f64,
    pub predicted_samples: usize,
    /// The largest per-frame movement of the shown avatar that was correction.
    pub largest_visible_correction_m: f64,
    pub snaps: u64,
    pub corrections: u64,
    pub mean_delay_ms: f64,
    pub snapshots_received: u64,
    pub snapshots_expected: u64,
    /// Inputs the server applied late (it used an older one for their tick).
    pub inputs_late: u64,
    /// Reconciliations, and the ticks they replayed.
    pub reconciliations: u64,
    pub ticks_replayed: u64,
    /// |predicted - server| at reconciled snapshots: p99 and max (m).
    pub reconcile_p99_m: f64,
    pub reconcile_max_m: f64,
}

/// A sum of errors: their squares, the largest, how many.
#[derive(Clone, Copy, Debug, Default)]
struct ErrorSum {
    squares: f64,
    max: f64,
    n: usize,
}

impl ErrorSum {
    fn add(&mut self, e: f64) {
        self.squares += e * e;
        self.max = self.max.max(e);
        self.n += 1;
    }

    fn rms(&self) -> f64 {
        if self.n > 0 {
            (self.squares / self.n as f64).sqrt()
        } else {
            0.0
        }
    }
}

/// The server's true state at one tick.
struct Truth {
    time: f64,
    particles: Vec<DVec3>,
    bodies: BTreeMap<u32, DVec3>,
}

/// Harness step: fine enough that delivery times are not rounded much.
const STEP: Duration = Duration::from_millis(2);
/// Frames are rendered every this many steps (60 Hz-ish).
const FRAME_STEPS: u32 = 8;

fn lerp_truth(history: &VecDeque<Truth>, time: f64) -> Option<(&Truth, &Truth, f64)> {
    let after = history.iter().position(|t| t.time >= time)?;
    if after == 0 {
        return None;
    }
    let (a, b) = (&history[after - 1], &history[after]);
    let alpha = if b.time > a.time {
        (time - a.time) / (b.time - a.time)
    } else {
        1.0
    };
    Some((a, b, alpha))
}

/// Runs `config` on the `playground` scene and measures client 0.
pub fn measure(config: QualityConfig) -> Quality {
    let server = playground_server(64);
    let mut h = Harness::new(server, config.seed);
    let link = LinkConfig {
        latency: config.rtt / 2,
        jitter: config.jitter,
        loss: config.loss,
        duplicate: 0.0,
        reorder: 0.0,
    };
    let options = ClientOptions {
        prediction: Some(config.prediction),
        ..ClientOptions::default()
    };
    let mut brains = Vec::new();
    for i in 0..config.clients {
        h.add_client_with(&format!("bot{i}"), link, options);
        brains.push(Brain::new(Behaviour::Wander, config.seed * 101 + i as u64));
    }
    let mut truth: VecDeque<Truth> = VecDeque::new();
    let mut predicted: BTreeMap<u64, DVec3> = BTreeMap::new();
    let radius = h.server.interest_radius();
    let mut all = ErrorSum::default();
    let mut near = ErrorSum::default();
    let mut prediction = ErrorSum::default();
    let (mut delay_sum, mut delay_n) = (0.0, 0usize);
    let mut last_tick = 0;
    let mut step = 0u32;
    let end = Duration::from_secs_f64(config.seconds);
    while h.now < end {
        let now = h.now;
        let frame = step.is_multiple_of(FRAME_STEPS);
        step += 1;
        if frame {
            for (peer, brain) in h.peers.iter_mut().zip(&mut brains) {
                let controls = brain.controls(now, &peer.core);
                peer.core.update(now, controls);
            }
        }
        h.step(STEP);
        let world = h.server.world();
        if h.server.tick_count() != last_tick {
            last_tick = h.server.tick_count();
            let bodies = world
                .bodies()
                .rigid_ids()
                .filter_map(|id| world.body_pose(id).map(|pose| (id.0, pose.position)))
                .collect();
            truth.push_back(Truth {
                time: world.time(),
                particles: world.particles().positions().to_vec(),
                bodies,
            });
            while truth.len() > 400 {
                truth.pop_front();
            }
            // The observed client's prediction for this tick, against the truth.
            if let (Some(shown), Some(index)) =
                (predicted.remove(&last_tick), h.peers[0].core.avatar_index())
                && h.now.as_secs_f64() >= config.warm_up
                && let Some(real) = world.particles().positions().get(index as usize)
            {
                prediction.add((shown - *real).length());
            }
            predicted.retain(|&t, _| t > last_tick);
        }
        if !frame || h.now.as_secs_f64() < config.warm_up {
            continue;
        }
        let observer = &h.peers[0].core;
        if let Some(p) = observer.predictor().filter(|p| p.is_started()) {
            predicted.entry(p.tick()).or_insert(p.visible_position());
        }
        let view = observer.view(h.now);
        if let Some(delay) = observer.interpolation_delay() {
            delay_sum += delay;
            delay_n += 1;
        }
        let Some((a, b, alpha)) = lerp_truth(&truth, view.render_time) else {
            continue;
        };
        let at = |pa: &DVec3, pb: &DVec3| pa.lerp(*pb, alpha);
        let own = observer.avatar_index().and_then(|i| {
            Some(at(
                a.particles.get(i as usize)?,
                b.particles.get(i as usize)?,
            ))
        });
        // No radius (0) means everything is near.
        let is_near = |p: DVec3| radius <= 0.0 || own.is_some_and(|o| o.distance(p) <= radius);
        let mut add = |real: DVec3, shown: DVec3| {
            let e = (real - shown).length();
            all.add(e);
            if is_near(real) {
                near.add(e);
            }
        };
        for body in &view.bodies {
            if let (Some(pa), Some(pb)) = (a.bodies.get(&body.id), b.bodies.get(&body.id)) {
                add(at(pa, pb), body.position);
            }
        }
        for particle in &view.particles {
            let i = particle.index as usize;
            if let (Some(pa), Some(pb)) = (a.particles.get(i), b.particles.get(i)) {
                add(at(pa, pb), particle.position);
            }
        }
    }
    let observer = &h.peers[0].core;
    let metrics = observer.metrics();
    let spacing = 1.0 / f64::from(ServerConfig::default().snapshot_hz);
    let correction = observer.predictor().map(|p| *p.correction());
    Quality {
        interpolation_rms_m: all.rms(),
        interpolation_max_m: all.max,
        interpolated_samples: all.n,
        near_interpolation_rms_m: near.rms(),
        near_interpolation_max_m: near.max,
        near_samples: near.n,
        predicted_rms_m: prediction.rms(),
        predicted_max_m: prediction.max,
        predicted_samples: prediction.n,
        largest_visible_correction_m: correction.map_or(0.0, |c| c.largest_step()),
        snaps: correction.map_or(0, |c| c.snaps()),
        corrections: metrics.corrections,
        mean_delay_ms: if delay_n > 0 {
            delay_sum / delay_n as f64 * 1e3
        } else {
            0.0
        },
        snapshots_received: metrics.snapshots_received,
        snapshots_expected: metrics.snapshots_expected(spacing),
        inputs_late: metrics.inputs_late,
        reconciliations: metrics.reconciliations,
        ticks_replayed: metrics.ticks_replayed,
        reconcile_p99_m: metrics.prediction_error_m.quantile(0.99),
        reconcile_max_m: metrics.prediction_error_m.max(),
    }
}
