//! Rigid bodies from particles (the seed's "rigid body dynamics as emerging
//! behaviour"): a tetrahedron and any convex point set, made rigid by
//! [`World::add_rigid`] (a rod between every pair, faces from the hull), and
//! the single-particle sphere. Boxes are [`World::add_box`].

use glam::{DQuat, DVec3};

use super::{Built, body_particles, check_mass, name_body};
use crate::bodies::{BodyId, BodyKind};
use crate::error::{PhysicsError, finite_vec, in_range};
use crate::material::Material;
use crate::particles::ParticleDesc;
use crate::world::World;

/// A regular tetrahedron of edge `size` centred on `centre`, rotated by `rotation`.
pub fn tetrahedron(
    world: &mut World,
    centre: DVec3,
    size: f64,
    rotation: DQuat,
    mass: f64,
    material: Material,
) -> Result<BodyId, PhysicsError> {
    in_range("tetrahedron size", size, 1.0e-6, 1.0e6, "1e-6 to 1e6 m")?;
    // Alternate corners of a cube of edge size/√2 form a regular tetrahedron of edge `size`.
    let h = size / (2.0 * std::f64::consts::SQRT_2);
    let corners = [
        DVec3::new(h, h, h),
        DVec3::new(h, -h, -h),
        DVec3::new(-h, h, -h),
        DVec3::new(-h, -h, h),
    ];
    let points: Vec<DVec3> = corners.iter().map(|c| centre + rotation * *c).collect();
    world.add_rigid(BodyKind::Tetrahedron, &points, None, mass, material)
}

/// Any convex point set made rigid: `points` are offsets from `centre`,
/// rotated by `rotation`; faces come from their convex hull (4 to 64 points,
/// not all on one plane). Points inside the hull still move with the body.
pub fn convex(
    world: &mut World,
    centre: DVec3,
    points: &[DVec3],
    rotation: DQuat,
    mass: f64,
    material: Material,
) -> Result<BodyId, PhysicsError> {
    finite_vec("convex centre", centre)?;
    let placed: Vec<DVec3> = points.iter().map(|p| centre + rotation * *p).collect();
    world.add_rigid(BodyKind::Convex, &placed, None, mass, material)
}

/// One particle of `radius`: a ball. It collides with other particles, static
/// colliders and the faces of rigid hulls.
pub fn sphere(
    world: &mut World,
    centre: DVec3,
    radius: f64,
    mass: f64,
    material: Material,
    name: Option<String>,
) -> Result<Built, PhysicsError> {
    check_mass(mass)?;
    in_range("sphere radius", radius, 1.0e-6, 1.0e6, "1e-6 to 1e6 m")?;
    let id = world.add_particle(ParticleDesc::new(centre, mass).with_radius(radius))?;
    world.set_material(id, material)?;
    let body = world.add_body(BodyKind::Sphere, &[id], None)?;
    name_body(world, body, name);
    Ok(Built {
        body,
        particles: body_particles(world, body),
    })
}
