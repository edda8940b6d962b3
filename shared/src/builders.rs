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

/// An open box of static colliders: a floor at `y = 0` (a half-space) and four
/// walls of `height`, enclosing `[-half_width, half_width]` in x and z.
pub fn open_box(
    world: &mut World,
    half_width: f64,
    height: f64,
    material: crate::collision::Material,
) -> Result<(), PhysicsError> {
    use crate::collision::Shape;
    world.add_collider(
        Shape::HalfSpace {
            point: DVec3::ZERO,
            normal: DVec3::Y,
        },
        material,
    )?;
    let thickness = 0.1;
    for (center, half) in [
        (
            DVec3::new(half_width + thickness, height / 2.0, 0.0),
            DVec3::new(thickness, height / 2.0, half_width + 2.0 * thickness),
        ),
        (
            DVec3::new(-half_width - thickness, height / 2.0, 0.0),
            DVec3::new(thickness, height / 2.0, half_width + 2.0 * thickness),
        ),
        (
            DVec3::new(0.0, height / 2.0, half_width + thickness),
            DVec3::new(half_width + 2.0 * thickness, height / 2.0, thickness),
        ),
        (
            DVec3::new(0.0, height / 2.0, -half_width - thickness),
            DVec3::new(half_width + 2.0 * thickness, height / 2.0, thickness),
        ),
    ] {
        world.add_collider(
            Shape::Box {
                center,
                rotation: glam::DQuat::IDENTITY,
                half_extents: half,
            },
            material,
        )?;
    }
    Ok(())
}

/// `count` spheres of `radius` and `mass` in a loose lattice above the floor,
/// inside `[-half_width, half_width]`, jittered deterministically by `seed` so
/// they do not stack in perfect columns. Returns the spheres.
pub fn pile(
    world: &mut World,
    count: usize,
    radius: f64,
    mass: f64,
    half_width: f64,
    seed: u64,
) -> Result<Vec<ParticleId>, PhysicsError> {
    let spacing = radius * 2.2;
    let per_row = ((2.0 * (half_width - radius)) / spacing).floor().max(1.0) as usize;
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut jitter = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * radius * 0.1
    };
    let mut ids = Vec::with_capacity(count);
    for k in 0..count {
        let layer = k / (per_row * per_row);
        let within = k % (per_row * per_row);
        let (i, j) = (within % per_row, within / per_row);
        let position = DVec3::new(
            -half_width + radius + spacing * (i as f64 + 0.5) + jitter(),
            radius * 2.0 + spacing * layer as f64,
            -half_width + radius + spacing * (j as f64 + 0.5) + jitter(),
        );
        ids.push(world.add_particle(ParticleDesc::new(position, mass).with_radius(radius))?);
    }
    Ok(ids)
}
