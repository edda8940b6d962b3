//! The world the server runs: the scene as built (its source and the
//! description a `Welcome` carries), the avatar pool after the scene's own
//! particles, the tick count and rate, and the fixed-step clock. A step
//! applies each playing session's input for the tick it names, then steps
//! the world once.

use std::time::Duration;

use quiver_physics::{DVec3, ParticleId, PhysicsError, World};
use quiver_protocol::PROTOCOL_VERSION;
use quiver_protocol::avatar::{self, AvatarSpec};
use quiver_protocol::control::{ServerControl, Welcome};
use quiver_protocol::describe::SceneDescription;
use quiver_protocol::{ProtocolError, codec};

use super::avatars::AvatarPool;
use super::clock::TickClock;
use super::config::{AvatarConfig, ServerConfig};
use super::persist::{STATE_FORMAT, SavedState, scene_digest};
use super::session::{ClientId, Session};

#[derive(Debug)]
pub struct Simulation {
    world: World,
    scene_source: String,
    description: SceneDescription,
    /// The scene's particles come first; the avatars follow.
    scene_particles: usize,
    avatars: AvatarPool,
    tick: u64,
    tick_hz: u32,
    clock: TickClock,
    /// Particles awake and asleep after the last step.
    sleep: SleepCounts,
}

/// How much of the world sleeps (`StepReport::awake`, `asleep`): what rests
/// costs the step nothing and a client that holds it nothing either.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SleepCounts {
    pub awake: u32,
    pub asleep: u32,
}

impl Simulation {
    /// `world` (built from `scene_source`) at `config.tick_hz`, with room for
    /// `config.max_clients` avatars.
    pub fn new(
        config: &ServerConfig,
        scene_source: String,
        mut world: World,
    ) -> Result<Self, PhysicsError> {
        world.set_dt(1.0 / f64::from(config.tick_hz))?;
        let scene_particles = world.particle_count();
        let avatars = AvatarPool::new(&mut world, config.max_clients, &config.avatar)?;
        let description = SceneDescription::of(&world);
        Ok(Self {
            world,
            scene_source,
            description,
            scene_particles,
            avatars,
            tick: 0,
            tick_hz: config.tick_hz,
            clock: TickClock::new(config.tick_hz),
            sleep: SleepCounts::default(),
        })
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn avatar_particles(&self) -> &[ParticleId] {
        self.avatars.particles()
    }

    pub fn scene_source(&self) -> &str {
        &self.scene_source
    }

    pub fn scene_particles(&self) -> usize {
        self.scene_particles
    }

    pub fn tick(&self) -> u64 {
        self.tick
    }

    pub fn tick_hz(&self) -> u32 {
        self.tick_hz
    }

    /// Particles awake and asleep after the last step.
    pub fn sleep_counts(&self) -> SleepCounts {
        self.sleep
    }

    /// How many steps are due at `now` (at most `max_catch_up`).
    pub fn steps_due(&mut self, now: Duration, max_catch_up: u32) -> u32 {
        self.clock.due(now, max_catch_up)
    }

    /// When the next step falls due.
    pub fn next_due(&self) -> Option<Duration> {
        self.clock.next_due()
    }

    /// Applies each of `playing`'s input for the next tick to its avatar and
    /// steps the world; returns how many inputs were applied.
    pub fn step<'a>(
        &mut self,
        playing: impl Iterator<Item = &'a mut Session>,
        spec: &AvatarSpec,
    ) -> u64 {
        let tick = self.tick + 1;
        let pool = &self.avatars;
        let grabbable = |p| !pool.is_avatar(p);
        let grab = |world: &World, id| avatar::nearest_grabbable(world, id, spec, &grabbable);
        let mut applied = 0;
        for session in playing {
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
                applied += 1;
            }
        }
        let report = self.world.step();
        self.sleep = SleepCounts {
            awake: report.awake,
            asleep: report.asleep,
        };
        self.tick = tick;
        applied
    }

    /// Steps at `hz` from now on, through `World::set_dt` (velocities kept):
    /// the new `dt`, or `None` when that is the rate already. Every sleeping
    /// island wakes, its previous positions rewritten by the same correction,
    /// so it wakes at rest rather than with a kick.
    pub fn set_rate(&mut self, hz: u32) -> Result<Option<f64>, String> {
        if !(1..=1000).contains(&hz) {
            return Err(format!("tick rate {hz} Hz is not in 1..=1000"));
        }
        if hz == self.tick_hz {
            return Ok(None);
        }
        let dt = 1.0 / f64::from(hz);
        self.world.set_dt(dt).map_err(|e| e.to_string())?;
        self.tick_hz = hz;
        self.clock.set_rate(hz);
        Ok(Some(dt))
    }

    /// A parked avatar placed at the next spawn point, if one is free.
    pub fn claim_avatar(&mut self, config: &AvatarConfig) -> Option<ParticleId> {
        self.avatars.claim(&mut self.world, config).ok().flatten()
    }

    /// Parks `avatar` again.
    pub fn release_avatar(&mut self, avatar: ParticleId) {
        // Parking cannot fail for a particle the pool made.
        let _ = self.avatars.release(&mut self.world, avatar);
    }

    /// The `Welcome` for `client` playing `avatar`.
    pub fn welcome(&self, client: ClientId, avatar: ParticleId, config: &ServerConfig) -> Welcome {
        Welcome {
            version: PROTOCOL_VERSION,
            client_id: client,
            avatar: avatar.0,
            avatar_spec: config.avatar.spec,
            tick_hz: self.tick_hz,
            dt: self.world.dt(),
            snapshot_hz: config.snapshot_hz,
            tick: self.tick,
            scene_source: self.scene_source.clone(),
            scene: self.description.clone(),
        }
    }

    /// The encoded size of the largest `Welcome` this scene can send (every
    /// number at its widest), to hold it to what a client accepts before
    /// anyone joins.
    pub fn largest_welcome_bytes(&self, config: &ServerConfig) -> Result<usize, ProtocolError> {
        let mut welcome = self.welcome(ClientId::MAX, ParticleId(u32::MAX), config);
        welcome.tick = u64::MAX;
        let message = ServerControl::Welcome(welcome);
        Ok(codec::encode(&message, "Welcome")?.len())
    }

    /// The world as it is now, for the state file: the scene's own particles
    /// (avatars belong to sessions, and a restarted server has none).
    pub fn save_state(&self) -> SavedState {
        let particles = self.world.particles();
        let n = self.scene_particles;
        let to_array = |p: &DVec3| p.to_array();
        SavedState {
            format: STATE_FORMAT,
            scene_sha256: scene_digest(&self.scene_source),
            tick: self.tick,
            tick_hz: self.tick_hz,
            time: self.world.time(),
            steps: self.world.step_count(),
            positions: particles.positions()[..n].iter().map(to_array).collect(),
            previous: particles.previous_positions()[..n]
                .iter()
                .map(to_array)
                .collect(),
        }
    }

    /// Puts back `saved`'s tick, clock and every scene particle's motion,
    /// exactly. The previous positions were taken at the saved rate's `dt`:
    /// the caller sets that rate first.
    pub fn restore(&mut self, saved: &SavedState) -> Result<(), PhysicsError> {
        let positions: Vec<DVec3> = saved.positions.iter().map(|&p| DVec3::from(p)).collect();
        let previous: Vec<DVec3> = saved.previous.iter().map(|&p| DVec3::from(p)).collect();
        self.world
            .restore_motion(&positions, &previous, saved.time, saved.steps)?;
        self.tick = saved.tick;
        Ok(())
    }
}
