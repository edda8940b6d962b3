//! Soft bodies: the shapes of the rigid and balloon builders with springs
//! (forces, [`World::add_spring`]) instead of rods, so they wobble and give.
//!
//! Hull contacts exist only for rigid bodies ([`World::add_rigid`]): a soft
//! body collides through its particles' radii (with other particles, with
//! rigid hulls) and with static colliders.

use glam::{DQuat, DVec3};

use super::balloon::{BalloonDesc, inflate, shell};
use super::{Built, check_mass, name_body};
use crate::bodies::BodyKind;
use crate::error::{PhysicsError, finite_vec, in_range};
use crate::material::Material;
use crate::particles::{ParticleDesc, ParticleId};
use crate::springs::SpringDesc;
use crate::world::World;

/// Spring settings of a soft body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoftDesc {
    /// N/m, per spring.
    pub stiffness: f64,
    /// N·s/m along each spring.
    pub damping: f64,
}

/// A soft box: 8 corner particles and a spring on each of their 28 pairs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoftBoxDesc {
    pub centre: DVec3,
    pub half_extents: DVec3,
    pub rotation: DQuat,
    /// Total mass (kg).
    pub mass: f64,
    /// Corner collision radius; `None`: a fifth of the smallest half extent.
    pub particle_radius: Option<f64>,
    pub material: Material,
    pub springs: SoftDesc,
}

fn springs_between(
    world: &mut World,
    pairs: impl Iterator<Item = (ParticleId, ParticleId)>,
    soft: SoftDesc,
) -> Result<(), PhysicsError> {
    for (a, b) in pairs {
        world.add_spring(SpringDesc {
            a,
            b,
            stiffness: soft.stiffness,
            damping: soft.damping,
            length: None,
        })?;
    }
    Ok(())
}

/// Builds a soft box and registers it as a `Soft` body (corners in the order
/// of [`World::add_box`]: bit 0 of the index is +x, bit 1 +y, bit 2 +z).
pub fn soft_box(
    world: &mut World,
    desc: &SoftBoxDesc,
    name: Option<String>,
) -> Result<Built, PhysicsError> {
    finite_vec("soft box centre", desc.centre)?;
    finite_vec("soft box half extents", desc.half_extents)?;
    if !(desc.half_extents.min_element() > 0.0) {
        return Err(PhysicsError::InvalidConstraint {
            kind: "soft box",
            reason: format!("half extents {} must be positive", desc.half_extents),
        });
    }
    check_mass(desc.mass)?;
    let radius = match desc.particle_radius {
        Some(r) => in_range("soft box particle radius", r, 0.0, 1.0e4, "0 to 1e4 m")?,
        None => 0.2 * desc.half_extents.min_element(),
    };
    let rotation = desc.rotation.normalize();
    let mut ids = Vec::with_capacity(8);
    for c in 0..8 {
        let sign = |bit: usize| if c & bit == 0 { -1.0 } else { 1.0 };
        let corner = DVec3::new(sign(1), sign(2), sign(4)) * desc.half_extents;
        let p =
            ParticleDesc::new(desc.centre + rotation * corner, desc.mass / 8.0).with_radius(radius);
        let id = world.add_particle(p)?;
        world.set_material(id, desc.material)?;
        ids.push(id);
    }
    let pairs: Vec<_> = (0..8)
        .flat_map(|i| (i + 1..8).map(move |j| (i, j)))
        .map(|(i, j)| (ids[i], ids[j]))
        .collect();
    springs_between(world, pairs.into_iter(), desc.springs)?;
    let body = world.add_body(BodyKind::Soft, &ids, None)?;
    name_body(world, body, name);
    Ok(Built {
        body,
        particles: ids,
    })
}

/// A balloon whose skin is springs on its edges (elastic: it stretches when
/// squashed) and whose gas is a volume constraint; registered as a `Soft` body.
/// `desc.slack` is not used.
pub fn soft_balloon(
    world: &mut World,
    desc: &BalloonDesc,
    springs: SoftDesc,
    name: Option<String>,
) -> Result<Built, PhysicsError> {
    let shell = shell(
        world,
        desc.centre,
        desc.radius,
        desc.subdivisions,
        desc.mass,
        desc.particle_radius,
        desc.material,
    )?;
    springs_between(world, shell.edges.iter().copied(), springs)?;
    inflate(world, &shell, desc.pressure)?;
    let body = world.add_body(BodyKind::Soft, &shell.particles, None)?;
    world.set_deformation_damping(body, desc.deformation_damping)?;
    name_body(world, body, name);
    Ok(Built {
        body,
        particles: shell.particles,
    })
}
