//! Islands and sleeping: what rests costs nothing.
//!
//! An **island** is a set of movable particles joined by constraints, springs
//! and the last substep's contacts (each constraint kind says which particles
//! it couples, [`crate::constraints::ConstraintSet::couple`], so a new kind
//! joins islands by saying so). Immovable particles and static colliders join
//! nothing: a pile on the floor is one island, two crates apart on the ground
//! are two. Islands are found by union-find at the end of a step, only when
//! some particle has rested long enough to sleep (`islands.rs`).
//!
//! A particle **rests** while every step moves it less than
//! [`SleepSettings::velocity`]` · dt` and each window of `time` moves it
//! less than `displacement · time` net (so a steady creep below the velocity
//! threshold but above `displacement` still counts as motion; a creep below
//! it does not, however long it lasts). An island whose every particle
//! has rested for [`SleepSettings::time`] goes to sleep, as in Box2D and
//! rapier: its velocities are zeroed (previous position = position) and its
//! positions kept exactly. From then on:
//!
//! - integration visits the awake particles only;
//! - through the collision stage and the solve the world's particles carry
//!   inverse masses with every sleeper's at 0 ([`Weights`]), so no projection
//!   moves a sleeper, no static contact is made for it, and the broad phase
//!   indexes the awake colliding particles only: two sleepers are never paired;
//! - when every movable particle sleeps, a step only counts time.
//!
//! A sleeping island **wakes** at once, whole, with the positions it slept
//! at, on a contact with an awake body (before each substep's contacts are
//! made, awake spheres and hulls are looked up in an index of the sleeping
//! ones, `wake.rs`), and on anything done to one of its particles through the
//! `World` API (an impulse, a force, a velocity, a teleport, a changed mass,
//! radius, material or constraint). A tick-rate or solver change wakes every
//! island: `World::set_dt` rewrites the previous positions of every particle,
//! sleepers included, with the world's own dt-change correction, so an island
//! wakes at rest (zero velocity stays zero) and resumes from where it slept.
//!
//! Rests are per particle, not per rigid body as in Box2D v3 and rapier, and
//! that is enough: a body's particles always share an island, so the
//! island's test (its slowest-resting particle) is the same as a test on
//! per-body timers that each take their corners' slowest. Measuring a body's
//! rigid motion instead (linear + angular · extent) would smooth the noise
//! of a shape-matched corner, but in a settled 200-box pile that noise is
//! 1–11% of the speed limit, so it decides nothing. Islands are found afresh
//! from this step's couplings each time, so they split wherever contacts are
//! gone without Box2D v3's deferred splitting.
//!
//! Everything is in particle order (union-find joins the lower root under the
//! higher, islands are listed by their lowest particle), so a world that
//! sleeps gives the same bits every run; a world where nothing sleeps gives
//! the same bits as one with sleeping off (the bookkeeping reads, never
//! writes, the motion).

mod islands;
mod wake;

pub(crate) use islands::WorldParts;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::bodies::BodySet;
use crate::error::{PhysicsError, in_range};
use crate::particles::Particles;

/// When resting islands go to sleep.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SleepSettings {
    /// Whether islands may sleep at all.
    pub enabled: bool,
    /// A particle rests while each step moves it less than this times `dt` (m/s).
    pub velocity: f64,
    /// ... and while it stays within this times `time` of where its rest
    /// began: the net drift it may have, per second (m/s).
    pub displacement: f64,
    /// An island sleeps once every particle in it has rested this long (s).
    pub time: f64,
}

impl Default for SleepSettings {
    /// Box2D's and rapier's defaults for the speed and the time (5 cm/s,
    /// half a second), and at most 5 mm of drift in that half second.
    fn default() -> Self {
        Self {
            enabled: true,
            velocity: 0.05,
            displacement: 0.01,
            time: 0.5,
        }
    }
}

impl SleepSettings {
    /// Nothing sleeps: every step integrates and solves everything (what the
    /// solver benchmarks measure).
    pub fn off() -> Self {
        Self {
            enabled: false,
            ..Self::default()
        }
    }

    pub fn validate(&self) -> Result<(), PhysicsError> {
        in_range("sleep velocity", self.velocity, 0.0, 1.0e3, "0 to 1000 m/s")?;
        in_range(
            "sleep displacement",
            self.displacement,
            0.0,
            1.0e3,
            "0 to 1000 m/s",
        )?;
        in_range("sleep time", self.time, 1.0e-6, 1.0e6, "1e-6 to 1e6 s")?;
        Ok(())
    }
}

/// What a step's rest update found.
#[derive(Clone, Copy, Debug, Default)]
struct Rested {
    /// Awake movable particles that have rested long enough to sleep.
    candidates: usize,
    /// Some of them reached that in this step.
    new: bool,
}

/// `island_of` for a particle that is awake.
const AWAKE: u32 = u32::MAX;
/// `hull_of` for a particle that is no hull's corner.
const NO_HULL: u32 = u32::MAX;

/// The inverse masses the particles do not hold: between steps the particles
/// hold the real ones and this the copy with every sleeper's at 0; during a
/// step with sleepers ([`Weights::mask`]) the two are swapped, so every stage
/// reads the sleepers as immovable without a test of its own.
#[derive(Debug, Default)]
struct Weights {
    other: Vec<f64>,
    masked: bool,
}

impl Weights {
    /// The real inverse mass of particle `i`.
    fn real(&self, particles: &Particles, i: usize) -> f64 {
        if self.masked {
            self.other[i]
        } else {
            particles.inv_mass[i]
        }
    }

    /// Writes particle `i`'s masked weight (0 when asleep), in whichever
    /// array holds the masked copy now.
    fn set(&mut self, particles: &mut Particles, i: usize, asleep: bool) {
        let weight = if asleep { 0.0 } else { self.real(particles, i) };
        if self.masked {
            particles.inv_mass[i] = weight;
        } else {
            self.other[i] = weight;
        }
    }

    fn mask(&mut self, particles: &mut Particles) {
        if !self.masked {
            std::mem::swap(&mut self.other, &mut particles.inv_mass);
            self.masked = true;
        }
    }

    fn unmask(&mut self, particles: &mut Particles) {
        if self.masked {
            std::mem::swap(&mut self.other, &mut particles.inv_mass);
            self.masked = false;
        }
    }
}

/// The sleep state of a world: per particle, its rest and its island if it
/// sleeps; the sleeping islands; the lists and the index the step uses while
/// some sleep.
#[derive(Debug, Default)]
pub(crate) struct Sleep {
    pub(crate) settings: SleepSettings,
    /// Seconds each particle has rested (0 while it moves, and while it sleeps).
    rest: Vec<f64>,
    /// Where each particle was at the end of the last step.
    last: Vec<DVec3>,
    /// Where each particle's current drift window began, and the seconds
    /// since (a window is [`SleepSettings::time`] long).
    anchor: Vec<DVec3>,
    window: Vec<f64>,
    /// The sleeping island of each particle, or [`AWAKE`].
    island_of: Vec<u32>,
    /// Particles that may never sleep (none when absent).
    never: Option<Vec<bool>>,
    /// The sleeping islands' particles, by island (empty: a free slot).
    islands: Vec<Vec<u32>>,
    free: Vec<u32>,
    asleep: usize,
    weights: Weights,
    /// While some sleep: the awake particles, the awake colliding ones, and
    /// how many awake ones can move.
    awake: Vec<u32>,
    awake_members: Vec<u32>,
    awake_movable: usize,
    /// The lists and the wake index are stale.
    dirty: bool,
    /// Steps since the islands were last looked for ([`islands::ISLAND_PERIOD`]).
    since_islands: u32,
    wake: wake::WakeIndex,
    /// Per particle: the rigid hull it is a corner of (a world body index,
    /// [`NO_HULL`] for none), looked up as its hull, not alone; the hulls.
    hull_of: Vec<u32>,
    hulls: Vec<u32>,
}

impl Sleep {
    /// How many particles sleep.
    pub(crate) fn asleep(&self) -> usize {
        self.asleep
    }

    pub(crate) fn is_asleep(&self, i: usize) -> bool {
        self.island_of.get(i).is_some_and(|&k| k != AWAKE)
    }

    /// Whether there are sleepers and no movable particle is awake: then a
    /// step has nothing to do. `members` are the colliding particles.
    pub(crate) fn everything_asleep(&mut self, particles: &Particles, members: &[u32]) -> bool {
        if self.asleep == 0 {
            return false;
        }
        self.refresh(particles, members);
        self.awake_movable == 0
    }

    /// After particles, masses, bodies or colliding particles changed (the
    /// world's rebuild, between steps): sizes the per-particle state and
    /// recomputes the masked weights and the hulls.
    pub(crate) fn prepare(&mut self, particles: &Particles, bodies: &BodySet) {
        let n = particles.len();
        let positions = &particles.position;
        self.rest.resize(n, 0.0);
        self.window.resize(n, 0.0);
        self.island_of.resize(n, AWAKE);
        for list in [&mut self.last, &mut self.anchor] {
            let known = list.len().min(n);
            list.truncate(known);
            list.extend_from_slice(&positions[known..]);
        }
        if let Some(never) = &mut self.never {
            never.resize(n, false);
        }
        let island_of = &self.island_of;
        self.weights.other.clear();
        self.weights.other.extend(
            (particles.inv_mass.iter().zip(island_of))
                .map(|(&w, &k)| if k == AWAKE { w } else { 0.0 }),
        );
        self.hull_of.clear();
        self.hull_of.resize(n, NO_HULL);
        self.hulls.clear();
        for id in bodies.rigid_ids() {
            let Some(body) = bodies.get(id) else { continue };
            if body.rigid.as_ref().is_some_and(|r| !r.faces.is_empty()) {
                self.hulls.push(id.0);
                body.particles
                    .iter()
                    .for_each(|&p| self.hull_of[p as usize] = id.0);
            }
        }
        self.dirty = true;
    }

    /// Stops particle `i` from ever sleeping (`false`), or lets it again.
    pub(crate) fn set_can_sleep(&mut self, i: usize, count: usize, can: bool) {
        if can && self.never.is_none() {
            return;
        }
        let never = self.never.get_or_insert_with(|| vec![false; count]);
        never.resize(count, false);
        never[i] = !can;
    }

    /// Before a step's substeps, when some particles sleep: the particles
    /// take the masked weights and the awake lists are brought up to date.
    pub(crate) fn begin_step(&mut self, particles: &mut Particles, members: &[u32]) {
        if self.asleep == 0 {
            return;
        }
        self.weights.mask(particles);
        self.refresh(particles, members);
    }

    /// After the substeps: the particles take back their real weights.
    pub(crate) fn end_step(&mut self, particles: &mut Particles) {
        self.weights.unmask(particles);
    }

    /// Brings the awake lists up to date after islands slept or woke.
    fn refresh(&mut self, particles: &Particles, members: &[u32]) {
        if !self.dirty {
            return;
        }
        let awake = |&i: &u32| self.island_of[i as usize] == AWAKE;
        self.awake.clear();
        self.awake
            .extend((0..self.island_of.len() as u32).filter(awake));
        self.awake_members.clear();
        self.awake_members
            .extend(members.iter().copied().filter(awake));
        self.awake_movable = (self.awake.iter())
            .filter(|&&i| self.weights.real(particles, i as usize) > 0.0)
            .count();
        self.dirty = false;
    }

    /// The awake particles while some sleep (`None`: all are awake).
    pub(crate) fn awake(&self) -> Option<&[u32]> {
        (self.asleep > 0).then_some(self.awake.as_slice())
    }

    /// The awake colliding particles while some sleep (`None`: all are awake).
    pub(crate) fn awake_members(&self) -> Option<&[u32]> {
        (self.asleep > 0).then_some(self.awake_members.as_slice())
    }

    /// Wakes the island particle `i` sleeps in, if it sleeps.
    pub(crate) fn wake_particle(&mut self, particles: &mut Particles, i: usize) {
        if let Some(&k) = self.island_of.get(i)
            && k != AWAKE
        {
            self.wake_island(particles, k);
        }
    }

    /// Wakes every island.
    pub(crate) fn wake_all(&mut self, particles: &mut Particles) {
        for k in 0..self.islands.len() as u32 {
            if !self.islands[k as usize].is_empty() {
                self.wake_island(particles, k);
            }
        }
    }

    /// Island `k` wakes where it slept, at rest; its particles start resting
    /// from zero, so it sleeps again only after a whole `time` at rest.
    fn wake_island(&mut self, particles: &mut Particles, k: u32) {
        let members = std::mem::take(&mut self.islands[k as usize]);
        for &p in &members {
            let i = p as usize;
            self.island_of[i] = AWAKE;
            self.weights.set(particles, i, false);
            self.rest[i] = 0.0;
            self.window[i] = 0.0;
            self.last[i] = particles.position[i];
            self.anchor[i] = particles.position[i];
        }
        self.asleep -= members.len();
        self.free.push(k);
        self.dirty = true;
        self.wake.invalidate();
    }

    /// Island `members` (an awake island, in particle order) goes to sleep:
    /// zero velocity, weight 0, positions kept.
    fn put_to_sleep(&mut self, particles: &mut Particles, members: Vec<u32>) {
        let k = match self.free.pop() {
            Some(k) => k,
            None => {
                self.islands.push(Vec::new());
                (self.islands.len() - 1) as u32
            }
        };
        for &p in &members {
            let i = p as usize;
            self.island_of[i] = k;
            self.weights.set(particles, i, true);
            self.rest[i] = 0.0;
            particles.previous[i] = particles.position[i];
        }
        self.asleep += members.len();
        self.islands[k as usize] = members;
        self.dirty = true;
        self.wake.invalidate();
    }

    /// At the end of a step of `dt`: updates every awake particle's rest and
    /// says how many have rested `time` or longer (the candidates whose
    /// islands may sleep), and whether any of them reached it in this step.
    fn update_rest(&mut self, particles: &Particles, dt: f64) -> Rested {
        let SleepSettings {
            velocity,
            displacement,
            time,
            ..
        } = self.settings;
        let (step_limit, drift_limit) = (velocity * dt, displacement * time);
        let mut rested = Rested::default();
        for i in 0..particles.len() {
            if self.island_of[i] != AWAKE || particles.inv_mass[i] == 0.0 {
                continue;
            }
            let p = particles.position[i];
            let moved = p.distance(self.last[i]);
            self.last[i] = p;
            let never = self.never.as_ref().is_some_and(|n| n[i]);
            if never || !(moved <= step_limit) || !(p.distance(self.anchor[i]) <= drift_limit) {
                self.rest[i] = 0.0;
                self.window[i] = 0.0;
                self.anchor[i] = p;
                continue;
            }
            let before = self.rest[i];
            self.rest[i] += dt;
            // The drift allowance is a speed: each window of `time` is checked
            // whole, then the next starts where this one ended. Measured from
            // where the rest began instead, a creep far below the allowance
            // (a settled pile of boxes settles by tenths of a millimetre a
            // second for many seconds) uses it up and restarts the rest.
            self.window[i] += dt;
            if self.window[i] >= time {
                self.window[i] = 0.0;
                self.anchor[i] = p;
            }
            if self.rest[i] >= time {
                rested.candidates += 1;
                rested.new |= before < time;
            }
        }
        rested
    }
}
