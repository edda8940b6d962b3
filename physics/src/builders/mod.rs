//! Builders for common objects, shared by scenes, tests, benchmarks and the
//! server: one file per family. Each builder adds particles and constraints to a
//! [`World`] and registers them as a [`crate::bodies::Body`] (via
//! [`World::add_body`], [`World::add_rigid`] or [`World::add_box`]) so that
//! tools know which particles form which object.
//!
//! Masses given to builders are the mass of the whole body unless a function
//! says otherwise (`rope`, `cloth` and `pile` keep their historical per-particle
//! masses).

mod balloon;
mod cloth;
mod ground;
mod pile;
mod ragdoll;
mod rigid;
mod rope;
mod soft;
mod stacks;

pub use balloon::{BalloonDesc, balloon, icosphere};
pub use cloth::{ClothDesc, ClothPin, cloth, cloth_body};
pub use ground::{grounded_world, grounded_world_with};
pub use pile::{PileDesc, open_box, pile, sphere_pile};
pub use ragdoll::{Joint, Ragdoll, RagdollDesc, ragdoll, ragdoll_particle_names};
pub use rigid::{convex, sphere, tetrahedron};
pub use rope::{Link, RopeDesc, rope, rope_body};
pub use soft::{SoftBoxDesc, SoftDesc, soft_balloon, soft_box};
pub use stacks::{BoxPileDesc, CubesDesc, PyramidDesc, box_pile, cubes, pyramid};

use crate::bodies::BodyId;
use crate::error::PhysicsError;
use crate::particles::ParticleId;
use crate::world::World;

/// What a builder made: the body and its particles, in the builder's order.
#[derive(Clone, Debug, PartialEq)]
pub struct Built {
    pub body: BodyId,
    pub particles: Vec<ParticleId>,
}

/// Names body `id` (tools and snapshots show it).
pub fn name_body(world: &mut World, id: BodyId, name: Option<String>) {
    if let Some(body) = world.bodies.bodies.get_mut(id.0 as usize) {
        body.name = name;
    }
}

/// The particles of body `id` as ids.
pub(crate) fn body_particles(world: &World, id: BodyId) -> Vec<ParticleId> {
    world
        .bodies()
        .get(id)
        .map(|b| b.particles.iter().map(|&p| ParticleId(p)).collect())
        .unwrap_or_default()
}

/// Refuses a count outside `min..=max`; `expected` says the range in words.
pub(crate) fn check_count(
    what: &'static str,
    value: usize,
    (min, max): (usize, usize),
    expected: &'static str,
) -> Result<(), PhysicsError> {
    if value < min || value > max {
        return Err(PhysicsError::OutOfRange {
            what,
            value: value as f64,
            expected,
        });
    }
    Ok(())
}

/// Refuses a body mass that is not finite and positive (at most 1e12 kg).
pub(crate) fn check_mass(mass: f64) -> Result<f64, PhysicsError> {
    crate::error::in_range(
        "body mass",
        mass,
        1.0e-9,
        1.0e12,
        "greater than 0, at most 1e12 kg",
    )
}

/// A deterministic xorshift generator for builders that jitter (piles, cubes):
/// the same seed gives the same scene on every machine.
#[derive(Clone, Debug)]
pub(crate) struct Jitter(u64);

impl Jitter {
    pub(crate) fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    /// A uniform number in `[-0.5, 0.5)`.
    pub(crate) fn next(&mut self) -> f64 {
        let s = &mut self.0;
        *s ^= *s << 13;
        *s ^= *s >> 7;
        *s ^= *s << 17;
        (*s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}
