//! Piles of spheres in an open box: the broad-phase and contact workload of
//! the benchmarks, the `sphere-pile` scene and the collision tests.

use glam::DVec3;

use super::{Built, Jitter, check_count, check_mass, name_body};
use crate::bodies::BodyKind;
use crate::error::{PhysicsError, in_range};
use crate::particles::{ParticleDesc, ParticleId};
use crate::world::World;
use crate::{Material, Shape};

/// An open box of static colliders: a floor at `y = 0` (a half-space) and four
/// walls of `height`, enclosing `[-half_width, half_width]` in x and z.
pub fn open_box(
    world: &mut World,
    half_width: f64,
    height: f64,
    material: Material,
) -> Result<(), PhysicsError> {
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

/// `count` spheres of `radius` and `mass` (each) in a loose lattice above the
/// floor, inside `[-half_width, half_width]`, jittered deterministically by
/// `seed` so they do not stack in perfect columns. Registers them as one `Pile`
/// body whose spheres still collide with each other. Returns the spheres.
pub fn pile(
    world: &mut World,
    count: usize,
    radius: f64,
    mass: f64,
    half_width: f64,
    seed: u64,
) -> Result<Vec<ParticleId>, PhysicsError> {
    Ok(lattice(world, count, radius, mass, half_width, seed)?
        .map_or_else(Vec::new, |b| b.particles))
}

/// The pile's spheres and, unless `count` is 0, its body.
fn lattice(
    world: &mut World,
    count: usize,
    radius: f64,
    mass: f64,
    half_width: f64,
    seed: u64,
) -> Result<Option<Built>, PhysicsError> {
    let spacing = radius * 2.2;
    let per_row = ((2.0 * (half_width - radius)) / spacing).floor().max(1.0) as usize;
    let mut jitter = Jitter::new(seed);
    let mut ids = Vec::with_capacity(count);
    for k in 0..count {
        let layer = k / (per_row * per_row);
        let within = k % (per_row * per_row);
        let (i, j) = (within % per_row, within / per_row);
        let position = DVec3::new(
            -half_width + radius + spacing * (i as f64 + 0.5) + jitter.next() * radius * 0.1,
            radius * 2.0 + spacing * layer as f64,
            -half_width + radius + spacing * (j as f64 + 0.5) + jitter.next() * radius * 0.1,
        );
        ids.push(world.add_particle(ParticleDesc::new(position, mass).with_radius(radius))?);
    }
    if ids.is_empty() {
        return Ok(None);
    }
    let body = world.add_body(BodyKind::Pile, &ids, None)?;
    // A pile is many bodies in one: its spheres collide with each other.
    for &id in &ids {
        world.set_collision_group(id, 0)?;
    }
    Ok(Some(Built {
        body,
        particles: ids,
    }))
}

/// A pile of spheres in its open box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PileDesc {
    pub count: usize,
    pub radius: f64,
    /// Mass of each sphere (kg).
    pub mass: f64,
    /// The box encloses `[-half_width, half_width]` in x and z, centred on the origin.
    pub half_width: f64,
    pub wall_height: f64,
    pub seed: u64,
    /// The spheres' and the box's material.
    pub material: Material,
}

/// Builds the open box and the pile in it; the pile is one `Pile` body.
pub fn sphere_pile(
    world: &mut World,
    desc: &PileDesc,
    name: Option<String>,
) -> Result<Built, PhysicsError> {
    check_count("pile count", desc.count, (1, 1 << 22), "1 to 4194304")?;
    in_range("pile radius", desc.radius, 1.0e-4, 1.0e3, "1e-4 to 1e3 m")?;
    check_mass(desc.mass)?;
    in_range(
        "pile half width",
        desc.half_width,
        1.0e-3,
        1.0e5,
        "1e-3 to 1e5 m",
    )?;
    in_range(
        "pile wall height",
        desc.wall_height,
        1.0e-3,
        1.0e5,
        "1e-3 to 1e5 m",
    )?;
    if desc.half_width < 2.0 * desc.radius {
        return Err(PhysicsError::InvalidConstraint {
            kind: "pile",
            reason: "the box is narrower than one sphere".into(),
        });
    }
    open_box(world, desc.half_width, desc.wall_height, desc.material)?;
    let (count, r, m, w, seed) = (
        desc.count,
        desc.radius,
        desc.mass,
        desc.half_width,
        desc.seed,
    );
    let built = lattice(world, count, r, m, w, seed)?.ok_or(PhysicsError::OutOfRange {
        what: "pile count",
        value: 0.0,
        expected: "1 to 4194304",
    })?;
    for &p in &built.particles {
        world.set_material(p, desc.material)?;
    }
    name_body(world, built.body, name);
    Ok(built)
}
