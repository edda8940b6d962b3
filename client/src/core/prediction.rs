//! Client-side prediction of the player's own avatar.
//!
//! The client builds the server's scene from the `Welcome` with the server's
//! engine (`quiver-physics`; see [`super::welcome`]), adds its own avatar to
//! that world, and steps it ahead of the
//! server: every input is applied at once, for the server tick at which it
//! will arrive. When a snapshot of tick `T` arrives, the world is rewound to
//! the server's state at `T` (both sides use the quantised numbers) and the
//! inputs of ticks after `T` are replayed. The difference between what was
//! shown and the new prediction goes into a [`Correction`] that is bled off
//! over a few frames.
//!
//! What is predicted is the avatar and what it touches in the prediction
//! world: the static geometry, stand-ins for the other players within
//! [`TOUCH_RADIUS`] (reset from every snapshot, then coasting: their inputs
//! are unknown) unless [`PredictionScope::Avatar`], and with
//! [`PredictionScope::Scene`] also the scene's own bodies (reset from every
//! snapshot). Only the own avatar is *shown* predicted; everything else is
//! shown interpolated.

use std::collections::VecDeque;

use quiver_physics::bodies::{BodyId, Pose};
use quiver_physics::{DVec3, ParticleDesc, ParticleId, World};
use quiver_protocol::avatar::{self, AvatarControl, AvatarSpec};
use quiver_protocol::datagram::Input;
use quiver_protocol::snapshot::quantize;

use super::correction::{Correction, SmoothingConfig};
use super::snapshots::ReceivedSnapshot;

/// Ticks of inputs kept for replay.
pub const MAX_HISTORY: usize = 256;
/// Other players this close to the avatar (centre to centre, m) are put into
/// the prediction world (as they were at the snapshot, coasting): what the
/// avatar may touch before the next snapshot.
pub const TOUCH_RADIUS: f64 = 4.0;
/// Where unused stand-ins for other players wait.
const PARKING: DVec3 = DVec3::new(0.0, -100_000.0, 0.0);
/// The collision group of every stand-in: they meet the avatar and the
/// static world but not each other. What matters is what the avatar
/// touches; stand-ins pushing each other (a crowd's contacts, most of a
/// bot's physics in one) are the server's business and come back in the
/// next snapshot.
const STAND_IN_GROUP: u32 = u32::MAX;
/// A prediction this close to the server's state at a snapshot's tick (a
/// couple of quantisation steps) is *confirmed*: a rewind and replay would
/// land within it, so the prediction world runs on untouched.
pub const CONFIRM_POSITION: f64 = 2.0 * quantize::POSITION_STEP;
/// The same for the avatar's velocity (m/s).
pub const CONFIRM_VELOCITY: f64 = 4.0 * quantize::VELOCITY_STEP;
/// Beyond the ticks a replay would cover, how far ahead (s) a confirmed
/// prediction must be safe from other players: until the next snapshot.
const CONFIRM_HORIZON: f64 = 0.1;

/// What the prediction world holds besides the avatar.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PredictionScope {
    /// The static geometry, the other players near the avatar, and the
    /// scene's own bodies (boxes, ropes, balls): what a game client with one
    /// player predicts.
    #[default]
    Scene,
    /// The static geometry and the other players near the avatar only: an
    /// order of magnitude cheaper, for many simulated players in one process.
    Players,
    /// The static geometry only: the avatar alone against the level, as
    /// many game clients predict their player. A push from another player
    /// is not foreseen and shows as a correction; with no one else in the
    /// world, a prediction the snapshot confirms is kept whoever is near,
    /// so a crowd costs no replays. The cheapest prediction, for load bots.
    Avatar,
}

impl PredictionScope {
    /// The scope's name, as flags and reports spell it.
    pub fn name(self) -> &'static str {
        match self {
            PredictionScope::Scene => "scene",
            PredictionScope::Players => "players",
            PredictionScope::Avatar => "avatar",
        }
    }
}

/// Why prediction could not start.
#[derive(Debug, thiserror::Error)]
pub enum PredictionError {
    #[error("the server's scene does not load here: {0}")]
    Scene(#[from] quiver_scene::SceneError),
    #[error("the prediction world refused a value: {0}")]
    Physics(#[from] quiver_physics::PhysicsError),
}

#[derive(Clone, Copy, Debug)]
struct Record {
    tick: u64,
    input: Input,
    /// The control state before this input.
    control: AvatarControl,
    /// The avatar's predicted position and velocity after this tick's step.
    position: DVec3,
    velocity: DVec3,
}

/// What a snapshot did to the prediction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outcome {
    /// Prediction (re)started from the snapshot: nothing was predicted past it.
    Started,
    /// The prediction matched the server within [`CONFIRM_POSITION`] and
    /// [`CONFIRM_VELOCITY`] with no other player in reach (or none
    /// predicted, [`PredictionScope::Avatar`]): kept as it was.
    Confirmed,
    /// Rewound to the server's state and this many ticks replayed.
    Replayed(usize),
    /// A replay was due but longer than the caller allowed: nothing done
    /// (a later snapshot reconciles instead).
    Deferred,
}

/// One snapshot reconciled: how far the prediction was from the server.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reconciled {
    pub tick: u64,
    /// |predicted - server| at the snapshot's tick (m).
    pub error: f64,
    pub outcome: Outcome,
}

impl Reconciled {
    /// Ticks replayed after the rewind.
    pub fn replayed(&self) -> usize {
        match self.outcome {
            Outcome::Replayed(ticks) => ticks,
            _ => 0,
        }
    }
}

/// The prediction world and its input history.
#[derive(Debug)]
pub struct Predictor {
    world: World,
    scope: PredictionScope,
    avatar: ParticleId,
    server_avatar: u32,
    spec: AvatarSpec,
    control: AvatarControl,
    /// The tick the world is at (its last step was this tick's).
    tick: u64,
    started: bool,
    history: VecDeque<Record>,
    correction: Correction,
    last_reconciled: u64,
    /// Server particles from this index on are players (the scene's come first).
    first_player: u32,
    /// Stand-ins for nearby other players: server index → local particle.
    proxies: std::collections::BTreeMap<u32, ParticleId>,
    spare_proxies: Vec<ParticleId>,
}

impl Predictor {
    /// Predicts in `world` (the server's scene built whole for
    /// [`PredictionScope::Scene`], its static part for
    /// [`PredictionScope::Players`] and [`PredictionScope::Avatar`]) at step `dt`, with the avatar that is
    /// particle `server_avatar` in the server's snapshots, where the
    /// particles from `first_player` on are players.
    pub fn new(
        mut world: World,
        dt: f64,
        server_avatar: u32,
        spec: AvatarSpec,
        scope: PredictionScope,
        first_player: u32,
    ) -> Result<Self, PredictionError> {
        world.set_dt(dt)?;
        let avatar = world
            .add_particle(ParticleDesc::new(DVec3::ZERO, spec.mass).with_radius(spec.radius))?;
        Ok(Self {
            world,
            scope,
            avatar,
            server_avatar,
            spec,
            control: AvatarControl::default(),
            tick: 0,
            started: false,
            history: VecDeque::new(),
            correction: Correction::default(),
            last_reconciled: 0,
            first_player,
            proxies: std::collections::BTreeMap::new(),
            spare_proxies: Vec::new(),
        })
    }

    pub fn is_started(&self) -> bool {
        self.started
    }

    pub fn tick(&self) -> u64 {
        self.tick
    }

    pub fn scope(&self) -> PredictionScope {
        self.scope
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    /// The server's particle index of the avatar.
    pub fn server_avatar(&self) -> u32 {
        self.server_avatar
    }

    /// The predicted avatar position (no smoothing).
    pub fn position(&self) -> DVec3 {
        self.world.particles().positions()[self.avatar.index()]
    }

    pub fn velocity(&self) -> DVec3 {
        self.world.velocity(self.avatar).unwrap_or(DVec3::ZERO)
    }

    /// What a renderer shows: the prediction plus the fading correction.
    pub fn visible_position(&self) -> DVec3 {
        self.position() + self.correction.offset()
    }

    pub fn correction(&self) -> &Correction {
        &self.correction
    }

    pub fn set_smoothing(&mut self, config: SmoothingConfig) {
        self.correction = Correction::new(config);
    }

    /// Keeps showing the avatar `delta` away from the prediction, fading (the
    /// prediction jumped ahead in time, not through space).
    pub fn absorb_jump(&mut self, delta: DVec3) {
        self.correction.absorb(delta);
    }

    /// Bleeds the visible correction off over `elapsed` seconds.
    pub fn advance_correction(&mut self, elapsed: f64) {
        self.correction.advance(elapsed);
    }

    /// The server changed its step.
    pub fn set_dt(&mut self, dt: f64) {
        // A refused dt (not positive) leaves the old one: the server checks it.
        let _ = self.world.set_dt(dt);
    }

    /// Applies `input` (for tick `self.tick() + 1`) and steps.
    pub fn step(&mut self, input: Input) {
        let record_control = self.control;
        self.apply(&input);
        self.tick = input.tick;
        self.history.push_back(Record {
            tick: input.tick,
            input,
            control: record_control,
            position: self.position(),
            velocity: self.velocity(),
        });
        while self.history.len() > MAX_HISTORY {
            self.history.pop_front();
        }
    }

    /// Puts the avatar at `position`, at rest (where a bench or a test
    /// starts it; play starts it from the server's snapshot).
    pub fn place_avatar(&mut self, position: DVec3) {
        let _ = self.world.teleport(self.avatar, position);
        let _ = self.world.set_velocity(self.avatar, DVec3::ZERO);
    }

    /// Jumps to `tick` without stepping (after a stall or at the start).
    pub fn skip_to(&mut self, tick: u64) {
        self.tick = tick;
        self.history.clear();
    }

    fn apply(&mut self, input: &Input) {
        let own = self.avatar;
        let spec = self.spec;
        let grab = |world: &World, id| avatar::nearest_grabbable(world, id, &spec, &|p| p != own);
        // Refusals cannot happen for a valid particle; they would only skip the input.
        let _ = avatar::apply_input(
            &mut self.world,
            self.avatar,
            input,
            &mut self.control,
            &self.spec,
            &grab,
        );
        self.world.step();
    }

    /// How many ticks a reconciliation with a snapshot of `tick` would replay.
    pub fn replay_length(&self, tick: u64) -> u64 {
        if self.started {
            self.tick.saturating_sub(tick)
        } else {
            0
        }
    }

    /// Rewinds to `snapshot` (the server's state at its tick) and replays the
    /// inputs after it, unless the prediction is confirmed or the replay
    /// would be longer than `max_replay` ticks. `None` when the snapshot
    /// lacks the avatar or is not newer than the last one reconciled.
    pub fn reconcile(
        &mut self,
        snapshot: &ReceivedSnapshot,
        max_replay: u64,
    ) -> Option<Reconciled> {
        let state = snapshot.particles.get(&self.server_avatar)?;
        if self.started && snapshot.tick <= self.last_reconciled {
            return None;
        }
        let server_position = quantize::position_from(state.position);
        let server_velocity = quantize::velocity_from(state.velocity);
        let predicted_then = self.history.iter().find(|r| r.tick == snapshot.tick);
        let error = predicted_then.map_or(0.0, |r| (r.position - server_position).length());
        let near = self.players_near(snapshot, server_position);
        let replay_length = self.replay_length(snapshot.tick);
        let confirmed = self.started
            && self.scope != PredictionScope::Scene
            && predicted_then.is_some_and(|r| {
                error <= CONFIRM_POSITION
                    && (r.velocity - server_velocity).length() <= CONFIRM_VELOCITY
            })
            && self.out_of_reach(replay_length, (server_position, server_velocity), &near);
        let outcome = if confirmed {
            Outcome::Confirmed
        } else if replay_length > max_replay {
            return Some(Reconciled {
                tick: snapshot.tick,
                error,
                outcome: Outcome::Deferred,
            });
        } else {
            self.rewind(snapshot, server_position, server_velocity, &near)
        };
        // Drop what the server has already decided.
        while self
            .history
            .front()
            .is_some_and(|r| r.tick <= snapshot.tick)
        {
            self.history.pop_front();
        }
        self.last_reconciled = snapshot.tick;
        Some(Reconciled {
            tick: snapshot.tick,
            error,
            outcome,
        })
    }

    /// Puts the world back to the server's state at `snapshot` and replays
    /// the inputs predicted after it.
    fn rewind(
        &mut self,
        snapshot: &ReceivedSnapshot,
        position: DVec3,
        velocity: DVec3,
        near: &[(u32, DVec3, DVec3)],
    ) -> Outcome {
        let shown_before = self.visible_position();
        self.set_state(snapshot, position, velocity, near);
        if !self.started || snapshot.tick >= self.tick {
            // Nothing predicted past this snapshot: start (or restart) from
            // it; a restart is a correction like any other.
            if self.started {
                self.correction
                    .absorb(shown_before - self.visible_position());
            } else {
                self.correction.clear();
            }
            self.started = true;
            self.tick = snapshot.tick;
            self.history.clear();
            return Outcome::Started;
        }
        let replay: Vec<Record> = self
            .history
            .drain(..)
            .filter(|r| r.tick > snapshot.tick)
            .collect();
        if let Some(first) = replay.first() {
            self.control = first.control;
        }
        for record in &replay {
            self.step(record.input);
        }
        self.correction
            .absorb(shown_before - self.visible_position());
        Outcome::Replayed(replay.len())
    }

    /// True when no other player, neither as the snapshot has them (`near`
    /// the avatar `at` with `velocity` there) nor as the prediction world's
    /// stand-ins, can touch or be grabbed by the avatar before the next
    /// snapshot: then a replay would only redo what the avatar did alone.
    fn out_of_reach(
        &self,
        replay_length: u64,
        (at, velocity): (DVec3, DVec3),
        near: &[(u32, DVec3, DVec3)],
    ) -> bool {
        let horizon = replay_length as f64 * self.world.dt() + CONFIRM_HORIZON;
        let acceleration = self.spec.move_force / self.spec.mass.max(f64::EPSILON);
        let contact = 2.0 * self.spec.radius + self.spec.grab_reach;
        // Both keep their speed and may speed up toward each other.
        let apart = |a: DVec3, a_velocity: DVec3, b: DVec3, b_velocity: DVec3| {
            let closing = a_velocity.length() + b_velocity.length() + 2.0 * acceleration * horizon;
            (a - b).length() > contact + closing * horizon
        };
        let positions = self.world.particles().positions();
        let (avatar_now, velocity_now) = (self.position(), self.velocity());
        near.iter()
            .all(|&(_, other, other_velocity)| apart(at, velocity, other, other_velocity))
            && self.proxies.values().all(|&id| {
                let v = self.world.velocity(id).unwrap_or(DVec3::ZERO);
                apart(avatar_now, velocity_now, positions[id.index()], v)
            })
    }

    /// The other players within [`TOUCH_RADIUS`] of `position` in
    /// `snapshot`: server index, position, velocity (none when only the
    /// avatar is predicted).
    fn players_near(
        &self,
        snapshot: &ReceivedSnapshot,
        position: DVec3,
    ) -> Vec<(u32, DVec3, DVec3)> {
        if self.scope == PredictionScope::Avatar {
            return Vec::new();
        }
        snapshot
            .particles
            .range(self.first_player..)
            .iter()
            .filter(|particle| particle.index != self.server_avatar)
            .filter_map(|particle| {
                let at = quantize::position_from(particle.position);
                ((at - position).length() <= TOUCH_RADIUS).then(|| {
                    (
                        particle.index,
                        at,
                        quantize::velocity_from(particle.velocity),
                    )
                })
            })
            .collect()
    }

    /// Puts the server's state of `snapshot` into the prediction world, with
    /// stand-ins for the players `near` the avatar.
    fn set_state(
        &mut self,
        snapshot: &ReceivedSnapshot,
        position: DVec3,
        velocity: DVec3,
        near: &[(u32, DVec3, DVec3)],
    ) {
        let _ = self.world.teleport(self.avatar, position);
        let _ = self.world.set_velocity(self.avatar, velocity);
        if self.scope == PredictionScope::Scene {
            self.set_scene_state(snapshot);
        }
        self.place_proxies(near);
    }

    /// The scene's own bodies and particles as the snapshot has them.
    fn set_scene_state(&mut self, snapshot: &ReceivedSnapshot) {
        for body in snapshot.bodies.values() {
            let id = BodyId(body.id);
            let pose = Pose {
                position: quantize::position_from(body.position),
                orientation: quantize::orientation_from(body.orientation),
            };
            if self.world.set_body_pose(id, pose).is_ok() {
                let v = quantize::velocity_from(body.velocity);
                if let Some(b) = self.world.bodies().get(id) {
                    let members = b.particles.clone();
                    for p in members {
                        let _ = self.world.set_velocity(ParticleId(p), v);
                    }
                }
            }
        }
        // Scene particles have the server's indices (below the avatar's).
        let scene_end = self.first_player.min(self.avatar.0);
        for particle in snapshot.particles.range(..scene_end) {
            let id = ParticleId(particle.index);
            let _ = self
                .world
                .teleport(id, quantize::position_from(particle.position));
            let _ = self
                .world
                .set_velocity(id, quantize::velocity_from(particle.velocity));
        }
    }

    /// Puts stand-ins for the other players in `near` (server index,
    /// position, velocity) and parks the rest.
    fn place_proxies(&mut self, near: &[(u32, DVec3, DVec3)]) {
        let gone: Vec<u32> = self
            .proxies
            .keys()
            .copied()
            .filter(|k| !near.iter().any(|(index, _, _)| index == k))
            .collect();
        for index in gone {
            if let Some(id) = self.proxies.remove(&index) {
                // Out of collisions and of the broad phase while unused.
                let _ = self.world.set_mass(id, 0.0);
                let _ = self.world.set_radius(id, 0.0);
                let _ = self.world.teleport(id, PARKING);
                self.spare_proxies.push(id);
            }
        }
        for &(index, at, v) in near {
            let id = match self.proxies.get(&index) {
                Some(&id) => id,
                None => {
                    let id = match self.spare_proxies.pop() {
                        Some(id) => id,
                        None => match self.world.add_particle(ParticleDesc::new(PARKING, 0.0)) {
                            Ok(id) => {
                                let _ = self.world.set_collision_group(id, STAND_IN_GROUP);
                                id
                            }
                            Err(_) => continue,
                        },
                    };
                    let _ = self.world.set_mass(id, self.spec.mass);
                    let _ = self.world.set_radius(id, self.spec.radius);
                    self.proxies.insert(index, id);
                    id
                }
            };
            let _ = self.world.teleport(id, at);
            let _ = self.world.set_velocity(id, v);
        }
    }
}
