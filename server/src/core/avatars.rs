//! Player avatars: a pool of sphere particles made when the server starts, so
//! that joining and leaving never change the world's particle arrays. A free
//! avatar is parked: immovable, far above the world, where nothing reaches it.

use quiver_physics::{DVec3, ParticleDesc, ParticleId, PhysicsError, World};

use super::config::AvatarConfig;

/// Where parked avatars wait (m above the origin), 2 m apart.
const PARKING_HEIGHT: f64 = 100_000.0;

#[derive(Debug)]
pub struct AvatarPool {
    particles: Vec<ParticleId>,
    free: Vec<usize>,
    next_spawn: usize,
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
            let desc = ParticleDesc::new(parking_spot(slot), 0.0).with_radius(config.spec.radius);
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
        world.set_mass(id, config.spec.mass)?;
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
    let spacing = 2.0 * config.spec.radius + 0.2;
    // Sunflower spiral: even spacing for any number of rounds.
    let angle = round as f64 * 2.399_963_229_728_653;
    let distance = spacing * (round as f64).sqrt();
    base + DVec3::new(angle.cos() * distance, 0.0, angle.sin() * distance)
}
