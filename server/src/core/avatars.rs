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
        let (spawn, k) = free_spawn(world, config, self.next_spawn);
        self.next_spawn = k + 1;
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

/// Spawn positions tried for a free one before a player is placed in the
/// last anyway (the contacts then push it out).
const SPAWN_TRIES: usize = 64;

/// The first spawn position from the `k`-th on that no particle overlaps,
/// and its number. Spirals of neighbouring spawn points meet once they grow
/// (a thousand players on 24 points), and players walk onto spawn points:
/// a player placed inside another is pushed out within one substep, at
/// tens of metres a second.
fn free_spawn(world: &World, config: &AvatarConfig, k: usize) -> (DVec3, usize) {
    let particles = world.particles();
    let radius = config.spec.radius;
    let free = |at: DVec3| {
        particles
            .positions()
            .iter()
            .zip(particles.radii())
            .all(|(p, r)| *r <= 0.0 || p.distance_squared(at) >= (r + radius) * (r + radius))
    };
    let mut last = (spawn_point(config, k), k);
    for k in k..k + SPAWN_TRIES {
        let at = spawn_point(config, k);
        if free(at) {
            return (at, k);
        }
        last = (at, k);
    }
    last
}

/// The `k`-th spawn position: the spawn points in turn, each round moved out
/// along a spiral, so that players of one spawn point never appear inside
/// each other.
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Two spawn points whose spirals meet after a few rounds, and a player
    /// standing where the next spawn would be: nobody appears inside anyone.
    #[test]
    fn a_crowd_joining_appears_without_overlap() {
        let mut world = quiver_physics::builders::grounded_world(4, 8, 1.0 / 60.0).expect("world");
        let config = AvatarConfig {
            spawn: vec![DVec3::new(0.0, 1.0, 0.0), DVec3::new(3.0, 1.0, 0.0)],
            ..AvatarConfig::default()
        };
        let mut pool = AvatarPool::new(&mut world, 200, &config).expect("pool");
        let first = pool
            .claim(&mut world, &config)
            .expect("claims")
            .expect("an avatar");
        // Walks onto the next spawn point.
        world.teleport(first, config.spawn[1]).expect("moves");
        let mut placed = vec![first];
        for _ in 1..200 {
            let id = pool
                .claim(&mut world, &config)
                .expect("claims")
                .expect("an avatar");
            placed.push(id);
        }
        let r = config.spec.radius;
        for (n, a) in placed.iter().enumerate() {
            let pa = world.position(*a).expect("placed");
            for b in &placed[n + 1..] {
                let pb = world.position(*b).expect("placed");
                assert!(
                    pa.distance(pb) >= 2.0 * r,
                    "{a:?} at {pa} and {b:?} at {pb}"
                );
            }
        }
        // Without the check the spirals overlap: the test can tell.
        let overlapping = (0..200).any(|k| {
            (k + 1..200).any(|j| {
                let (a, b) = (spawn_point(&config, k), spawn_point(&config, j));
                a.distance(b) < 2.0 * r
            })
        });
        assert!(overlapping, "the spirals alone should meet");
    }
}
