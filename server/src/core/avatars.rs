//! Player avatars: a pool of sphere particles made when the server starts, so
//! that joining and leaving never change the world's particle arrays. A free
//! avatar is parked: immovable, far above the world, where nothing reaches it.

use quiver_shared::protocol::datagram::Input;
use quiver_shared::{DVec3, ParticleDesc, ParticleId, PhysicsError, World};

use super::config::AvatarConfig;

/// Where parked avatars wait (m above the origin), 2 m apart.
const PARKING_HEIGHT: f64 = 100_000.0;
const UP: DVec3 = DVec3::Y;

#[derive(Debug)]
pub struct AvatarPool {
    particles: Vec<ParticleId>,
    free: Vec<usize>,
    next_spawn: usize,
}

/// Per-player avatar state kept between inputs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AvatarControl {
    pub jump_held: bool,
    /// The particle being grabbed, while the grab is held.
    pub grabbed: Option<ParticleId>,
}

fn parking_spot(slot: usize) -> DVec3 {
    DVec3::new(
        (slot % 1000) as f64 * 2.0,
        PARKING_HEIGHT,
        (slot / 1000) as f64 * 2.0,
    )
}

impl AvatarPool {
    /// Adds `count` parked avatars to `world`.
    pub fn new(
        world: &mut World,
        count: usize,
        config: &AvatarConfig,
    ) -> Result<Self, PhysicsError> {
        let mut particles = Vec::with_capacity(count);
        for slot in 0..count {
            let desc = ParticleDesc::new(parking_spot(slot), 0.0).with_radius(config.radius);
            particles.push(world.add_particle(desc)?);
        }
        Ok(Self {
            particles,
            free: (0..count).rev().collect(),
            next_spawn: 0,
        })
    }

    pub fn particles(&self) -> &[ParticleId] {
        &self.particles
    }

    pub fn is_avatar(&self, particle: ParticleId) -> bool {
        self.particles.first().is_some_and(|first| {
            particle.0 >= first.0 && (particle.0 - first.0) < self.particles.len() as u32
        })
    }

    /// Takes a parked avatar and places it at the next spawn point.
    pub fn claim(
        &mut self,
        world: &mut World,
        config: &AvatarConfig,
    ) -> Result<Option<ParticleId>, PhysicsError> {
        let Some(slot) = self.free.pop() else {
            return Ok(None);
        };
        let id = self.particles[slot];
        let spawn = spawn_point(config, self.next_spawn);
        self.next_spawn += 1;
        world.teleport(id, spawn)?;
        world.set_mass(id, config.mass)?;
        world.set_velocity(id, DVec3::ZERO)?;
        Ok(Some(id))
    }

    /// Parks an avatar again.
    pub fn release(&mut self, world: &mut World, id: ParticleId) -> Result<(), PhysicsError> {
        let Some(slot) = self.particles.iter().position(|&p| p == id) else {
            return Ok(());
        };
        world.set_mass(id, 0.0)?;
        world.teleport(id, parking_spot(slot))?;
        world.set_mass(id, 0.0)?;
        if !self.free.contains(&slot) {
            self.free.push(slot);
        }
        Ok(())
    }
}

/// The `k`-th spawn position: the spawn points in turn, each round moved out
/// along a spiral so that no two players ever appear inside each other.
fn spawn_point(config: &AvatarConfig, k: usize) -> DVec3 {
    let n = config.spawn.len();
    let round = k / n;
    let base = config.spawn[k % n];
    if round == 0 {
        return base;
    }
    let spacing = 2.0 * config.radius + 0.2;
    // Sunflower spiral: even spacing for any number of rounds.
    let angle = round as f64 * 2.399_963_229_728_653;
    let distance = spacing * (round as f64).sqrt();
    base + DVec3::new(angle.cos() * distance, 0.0, angle.sin() * distance)
}

/// Applies one tick of `input` to avatar `id`: a horizontal force toward the
/// wanted direction (none beyond `max_speed`), a jump on the press when
/// supported, a grab pulling the nearest particle within reach.
pub fn apply_input(
    world: &mut World,
    id: ParticleId,
    input: &Input,
    control: &mut AvatarControl,
    config: &AvatarConfig,
    grab_candidates: &dyn Fn(&World, ParticleId) -> Option<ParticleId>,
) -> Result<(), PhysicsError> {
    let wanted = input.sanitized_movement() * DVec3::new(1.0, 0.0, 1.0);
    let velocity = world.velocity(id)?;
    if wanted.length_squared() > 0.0 {
        let direction = wanted.normalize();
        if velocity.dot(direction) < config.max_speed {
            world.apply_force(id, wanted * config.move_force)?;
        }
    }
    if input.jump
        && !control.jump_held
        && world.is_supported(id, UP)?
        && velocity.y < config.jump_speed
    {
        world.apply_impulse(id, UP * ((config.jump_speed - velocity.y) * config.mass))?;
    }
    control.jump_held = input.jump;
    if input.grab {
        if control.grabbed.is_none() {
            control.grabbed = grab_candidates(world, id);
        }
        if let Some(target) = control.grabbed {
            let offset = world.position(id)? - world.position(target)?;
            let pull = offset * config.grab_stiffness;
            let pull = if pull.length() > config.move_force {
                pull.normalize() * config.move_force
            } else {
                pull
            };
            world.apply_force(target, pull)?;
            world.apply_force(id, -pull)?;
        }
    } else {
        control.grabbed = None;
    }
    Ok(())
}

/// The nearest movable particle (not an avatar) within reach of `id`.
pub fn nearest_grabbable(
    world: &World,
    id: ParticleId,
    pool: &AvatarPool,
    config: &AvatarConfig,
) -> Option<ParticleId> {
    let particles = world.particles();
    let here = particles.positions()[id.index()];
    let mut best: Option<(f64, ParticleId)> = None;
    for (i, (p, w)) in particles
        .positions()
        .iter()
        .zip(particles.inverse_masses())
        .enumerate()
    {
        let other = ParticleId(i as u32);
        if *w == 0.0 || other == id || pool.is_avatar(other) {
            continue;
        }
        let gap = (*p - here).length() - config.radius - particles.radii()[i];
        if gap <= config.grab_reach && best.is_none_or(|(g, _)| gap < g) {
            best = Some((gap, other));
        }
    }
    best.map(|(_, p)| p)
}
