//! Balloons: a closed triangle mesh (an icosphere) whose edges are skin links
//! and whose enclosed volume is held by a volume constraint, the gas (it pushes
//! along the surface normals, as a gas does): its rest volume is
//! `pressure × initial volume`.
//!
//! The skin of [`balloon`] is inextensible fabric: max_distance links that can
//! fold but never stretch beyond `(1 + slack)` times their starting length. A
//! sphere already holds the most volume its skin allows, so `pressure` above
//! about `(1 + slack)³` cannot be reached (the skin has the last say before the
//! gas does not: the two then fight); below it, the balloon is soft and
//! squashes at constant volume until its skin is taut. [`super::soft_balloon`]
//! has an elastic skin (springs) instead.
//!
//! The skin's mass is spread by area, as an even skin's is: the icosphere's
//! twelve five-linked vertices have the smallest triangles, and with an equal
//! share of the mass each they were heavier per area than the rest, pushed
//! less by the gas than their neighbours: squashed under a plate, the one
//! next to the contact patch slid along the skin at 1.13–1.16 times the
//! speed the volume allows (1.03–1.08 spread by area;
//! `scene/tests/balloon.rs`).

use std::collections::BTreeSet;

use glam::DVec3;

use super::{Built, check_count, check_mass, name_body};
use crate::bodies::BodyKind;
use crate::error::{PhysicsError, finite_vec, in_range};
use crate::material::Material;
use crate::particles::{ParticleDesc, ParticleId};
use crate::world::World;

/// A balloon.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BalloonDesc {
    pub centre: DVec3,
    pub radius: f64,
    /// Icosphere level: 12 · 4^level particles or so (0: 12, 1: 42, 2: 162, 3: 642).
    pub subdivisions: u32,
    /// Total mass of the skin (kg), spread over its particles by area (an
    /// even skin).
    pub mass: f64,
    /// Rest volume as a multiple of the starting volume.
    pub pressure: f64,
    /// How far each skin link may exceed its starting length, as a fraction.
    pub slack: f64,
    /// Collision radius of the skin particles; `None`: half the shortest edge,
    /// so neighbours touch and nothing slips between them.
    pub particle_radius: Option<f64>,
    pub material: Material,
    /// The fraction, 0 to 1, of the skin's motion relative to the balloon's
    /// rigid motion removed after every substep
    /// ([`World::set_deformation_damping`]): the gas's inertia and viscosity,
    /// which the volume constraint does not have. 0: none, the skin keeps the
    /// velocity every projection gives it.
    pub deformation_damping: f64,
}

impl BalloonDesc {
    pub fn new(centre: DVec3, radius: f64, mass: f64) -> Self {
        Self {
            centre,
            radius,
            subdivisions: 2,
            mass,
            pressure: 1.0,
            slack: 0.0,
            particle_radius: None,
            material: Material::default(),
            deformation_damping: 0.0,
        }
    }
}

/// A unit icosphere: vertices on the unit sphere and triangles wound outwards
/// (counter-clockwise seen from outside), `level` times subdivided.
pub fn icosphere(level: u32) -> (Vec<DVec3>, Vec<[u32; 3]>) {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut vertices: Vec<DVec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| DVec3::new(x, y, z).normalize())
    .collect();
    let mut triangles: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        let mut midpoints = std::collections::BTreeMap::new();
        let mut midpoint = |a: u32, b: u32, vertices: &mut Vec<DVec3>| -> u32 {
            let key = (a.min(b), a.max(b));
            *midpoints.entry(key).or_insert_with(|| {
                let m = (vertices[a as usize] + vertices[b as usize]).normalize();
                vertices.push(m);
                (vertices.len() - 1) as u32
            })
        };
        let mut finer = Vec::with_capacity(triangles.len() * 4);
        for [a, b, c] in triangles {
            let ab = midpoint(a, b, &mut vertices);
            let bc = midpoint(b, c, &mut vertices);
            let ca = midpoint(c, a, &mut vertices);
            finer.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        triangles = finer;
    }
    // Wind every triangle outwards (its normal along its centroid).
    for tri in &mut triangles {
        let [a, b, c] = tri.map(|i| vertices[i as usize]);
        if (b - a).cross(c - a).dot(a + b + c) < 0.0 {
            tri.swap(1, 2);
        }
    }
    (vertices, triangles)
}

/// The particles, triangles and unique edges of a balloon-shaped shell.
pub(crate) struct Shell {
    pub particles: Vec<ParticleId>,
    pub triangles: Vec<[ParticleId; 3]>,
    pub edges: Vec<(ParticleId, ParticleId)>,
}

/// Adds the particles of an icosphere shell of `radius` at `centre`.
pub(crate) fn shell(
    world: &mut World,
    centre: DVec3,
    radius: f64,
    subdivisions: u32,
    mass: f64,
    particle_radius: Option<f64>,
    material: Material,
) -> Result<Shell, PhysicsError> {
    finite_vec("balloon centre", centre)?;
    in_range("balloon radius", radius, 1.0e-4, 1.0e4, "1e-4 to 1e4 m")?;
    check_count(
        "balloon subdivisions",
        subdivisions as usize,
        (0, 5),
        "0 to 5",
    )?;
    check_mass(mass)?;
    let (unit, tris) = icosphere(subdivisions);
    let mut edges = BTreeSet::new();
    for [a, b, c] in &tris {
        for (p, q) in [(a, b), (b, c), (c, a)] {
            edges.insert((*p.min(q), *p.max(q)));
        }
    }
    let shortest = edges
        .iter()
        .map(|&(a, b)| (unit[a as usize] - unit[b as usize]).length() * radius)
        .fold(f64::INFINITY, f64::min);
    let particle_radius = match particle_radius {
        Some(r) => in_range("balloon particle radius", r, 0.0, 1.0e4, "0 to 1e4 m")?,
        None => 0.5 * shortest,
    };
    let shares = area_shares(&unit, &tris);
    let mut particles = Vec::with_capacity(unit.len());
    for (v, share) in unit.iter().zip(shares) {
        let p = ParticleDesc::new(centre + *v * radius, mass * share).with_radius(particle_radius);
        let id = world.add_particle(p)?;
        world.set_material(id, material)?;
        particles.push(id);
    }
    let id = |i: u32| particles[i as usize];
    Ok(Shell {
        triangles: tris.iter().map(|t| t.map(id)).collect(),
        edges: edges.iter().map(|&(a, b)| (id(a), id(b))).collect(),
        particles,
    })
}

/// Each vertex's share of the mesh's area: a third of each of its triangles'.
/// A skin of even thickness weighs as its area does, and the gas pushes each
/// vertex in proportion to its share of the area (its volume gradient), so
/// with the mass spread the same way every vertex of the skin is pushed to
/// the same speed.
pub(crate) fn area_shares(vertices: &[DVec3], triangles: &[[u32; 3]]) -> Vec<f64> {
    let mut area = vec![0.0; vertices.len()];
    for &[a, b, c] in triangles {
        let [pa, pb, pc] = [a, b, c].map(|i| vertices[i as usize]);
        let third = (pb - pa).cross(pc - pa).length() / 6.0;
        for v in [a, b, c] {
            area[v as usize] += third;
        }
    }
    let total: f64 = area.iter().sum();
    area.iter().map(|a| a / total).collect()
}

/// Adds the gas: a volume constraint at `pressure` times the shell's volume now.
pub(crate) fn inflate(world: &mut World, shell: &Shell, pressure: f64) -> Result<(), PhysicsError> {
    in_range("balloon pressure", pressure, 0.01, 100.0, "0.01 to 100")?;
    let triangles: Vec<[u32; 3]> = shell.triangles.iter().map(|t| t.map(|p| p.0)).collect();
    let now = crate::constraints::volume::mesh_volume(
        world.particles().positions(),
        shell.particles[0].0,
        &triangles,
        &[],
    );
    world.add_volume(
        &shell.particles,
        &shell.triangles,
        &[],
        Some(now * pressure),
    )?;
    Ok(())
}

/// Builds a balloon with an inextensible skin and registers it as a `Balloon` body.
pub fn balloon(
    world: &mut World,
    desc: &BalloonDesc,
    name: Option<String>,
) -> Result<Built, PhysicsError> {
    in_range("balloon slack", desc.slack, 0.0, 10.0, "0 to 10")?;
    let shell = shell(
        world,
        desc.centre,
        desc.radius,
        desc.subdivisions,
        desc.mass,
        desc.particle_radius,
        desc.material,
    )?;
    for &(a, b) in &shell.edges {
        let length = (world.position(a)? - world.position(b)?).length();
        world.add_max_distance(a, b, Some(length * (1.0 + desc.slack)))?;
    }
    inflate(world, &shell, desc.pressure)?;
    let body = world.add_body(BodyKind::Balloon, &shell.particles, None)?;
    world.set_deformation_damping(body, desc.deformation_damping)?;
    name_body(world, body, name);
    Ok(Built {
        body,
        particles: shell.particles,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::builders;

    /// The skin's mass goes with its area: every particle weighs the same per
    /// square metre of its share, and the twelve five-linked vertices, whose
    /// triangles are the icosphere's smallest, are the lightest.
    #[test]
    fn the_skin_weighs_as_its_area() {
        let mut world =
            builders::grounded_world_with(Default::default(), 1.0 / 60.0).expect("world");
        let desc = BalloonDesc::new(DVec3::new(0.0, 1.0, 0.0), 0.5, 0.5);
        let built = balloon(&mut world, &desc, None).expect("balloon");
        let (unit, triangles) = icosphere(desc.subdivisions);
        let mut area = vec![0.0; unit.len()];
        let mut links = vec![0; unit.len()];
        for &[a, b, c] in &triangles {
            let at = |i: u32| world.position(built.particles[i as usize]).expect("skin");
            let third = (at(b) - at(a)).cross(at(c) - at(a)).length() / 6.0;
            for v in [a, b, c] {
                area[v as usize] += third;
                links[v as usize] += 1;
            }
        }
        let total_area: f64 = area.iter().sum();
        let masses: Vec<f64> = built
            .particles
            .iter()
            .map(|&p| 1.0 / world.particles().inverse_masses()[p.index()])
            .collect();
        let total: f64 = masses.iter().sum();
        assert!((total - desc.mass).abs() < 1e-12, "{total} kg");
        for (m, a) in masses.iter().zip(&area) {
            let density = m / a;
            let even = desc.mass / total_area;
            assert!(
                (density / even - 1.0).abs() < 1e-9,
                "{density} kg/m² against {even}"
            );
        }
        let lightest = masses.iter().copied().fold(f64::INFINITY, f64::min);
        for (m, l) in masses.iter().zip(&links) {
            assert_eq!(*l == 5, *m < lightest * (1.0 + 1e-9), "{l} links, {m} kg");
        }
    }
}
