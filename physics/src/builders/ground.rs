//! The world most tests, examples and benchmarks of resting things start
//! from: a stepping of their own and a floor.

use glam::DVec3;

use crate::error::PhysicsError;
use crate::material::Material;
use crate::settings::WorldSettings;
use crate::shapes::Shape;
use crate::world::World;

/// A world of [`WorldSettings::stepping`] at `dt` on the ground: a static
/// half-space below `y = 0` of the default material.
pub fn grounded_world(substeps: u32, iterations: u32, dt: f64) -> Result<World, PhysicsError> {
    grounded_world_with(WorldSettings::stepping(substeps, iterations), dt)
}

/// [`grounded_world`] at any `settings`.
pub fn grounded_world_with(settings: WorldSettings, dt: f64) -> Result<World, PhysicsError> {
    let mut world = World::new(settings, dt)?;
    world.add_collider(
        Shape::HalfSpace {
            point: DVec3::ZERO,
            normal: DVec3::Y,
        },
        Material::default(),
    )?;
    Ok(world)
}
