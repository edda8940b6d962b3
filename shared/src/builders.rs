//! Builders for common objects, shared by scenes, tests, benchmarks and the server.

use glam::DVec3;

use crate::error::PhysicsError;
use crate::particles::{ParticleDesc, ParticleId};
use crate::world::World;

/// A chain of `segments` rods hanging from `start` along `direction`, each
/// `segment_length` long; `mass` per particle. The first particle is pinned
/// (immovable) when `pin_start`. Returns the particles in order.
pub fn rope(
    world: &mut World,
    start: DVec3,
    direction: DVec3,
    segments: usize,
    segment_length: f64,
    mass: f64,
    pin_start: bool,
) -> Result<Vec<ParticleId>, PhysicsError> {
    let direction = direction.normalize_or(DVec3::X);
    let mut ids = Vec::with_capacity(segments + 1);
    for i in 0..=segments {
        let position = start + direction * (segment_length * i as f64);
        let m = if i == 0 && pin_start { 0.0 } else { mass };
        ids.push(world.add_particle(ParticleDesc::new(position, m))?);
    }
    for pair in ids.windows(2) {
        world.add_distance(pair[0], pair[1], Some(segment_length))?;
    }
    Ok(ids)
}

/// A `width × height` grid of particles in the x-z plane at height `origin.y`,
/// `spacing` apart, with structural (horizontal, vertical) and, when `shear`,
/// diagonal distance constraints. Returns the particles row by row.
pub fn cloth(
    world: &mut World,
    origin: DVec3,
    width: usize,
    height: usize,
    spacing: f64,
    mass: f64,
    shear: bool,
) -> Result<Vec<ParticleId>, PhysicsError> {
    let mut ids = Vec::with_capacity(width * height);
    for j in 0..height {
        for i in 0..width {
            let position = origin + DVec3::new(i as f64 * spacing, 0.0, j as f64 * spacing);
            ids.push(world.add_particle(ParticleDesc::new(position, mass))?);
        }
    }
    let at = |i: usize, j: usize| ids[j * width + i];
    for j in 0..height {
        for i in 0..width {
            if i + 1 < width {
                world.add_distance(at(i, j), at(i + 1, j), None)?;
            }
            if j + 1 < height {
                world.add_distance(at(i, j), at(i, j + 1), None)?;
            }
            if shear && i + 1 < width && j + 1 < height {
                world.add_distance(at(i, j), at(i + 1, j + 1), None)?;
                world.add_distance(at(i + 1, j), at(i, j + 1), None)?;
            }
        }
    }
    Ok(ids)
}
