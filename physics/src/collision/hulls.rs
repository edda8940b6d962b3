//! The narrow phase for rigid hulls: which particles (corners of other rigid
//! bodies, free spheres) are inside or about to enter a rigid body's hull, and
//! through which face they came; the face contacts it makes are solved by
//! `constraints/contact/face.rs`.
//!
//! Edge–edge crossings of two boxes are not detected (only points in hulls); the
//! face chosen is the one the particle was most outside of at the start of the
//! substep (the one it came through).

use glam::DVec3;

use crate::constraints::contact::{FaceContact, FaceContactSet, Hull, face_plane};
use crate::material::Material;
use crate::particles::Particles;

/// Signed distance of `p` (radius `r`) to each face; returns the face with
/// the largest (least inside), and that distance.
fn least_inside(hulls: &[Hull], hull: usize, pos: &[DVec3], p: DVec3, r: f64) -> (u16, f64) {
    let mut best = (0u16, f64::NEG_INFINITY);
    for (f, face) in hulls[hull].faces.iter().enumerate() {
        let (n, c) = face_plane(pos, face);
        let d = (p - c).dot(n) - r;
        if d > best.1 {
            best = (f as u16, d);
        }
    }
    best
}

/// The face a particle came in through: among the faces it was (nearly) most
/// outside of at the start of the substep, the one it approached fastest.
/// Robust where a corner sits exactly on an edge of an aligned stack.
fn entry_face(
    hulls: &[Hull],
    hull: usize,
    pos: &[DVec3],
    previous: &[DVec3],
    i: usize,
    r: f64,
) -> u16 {
    let planes: Vec<(f64, f64)> = hulls[hull]
        .faces
        .iter()
        .map(|face| {
            let (n, c) = face_plane(pos, face);
            ((previous[i] - c).dot(n) - r, (pos[i] - c).dot(n) - r)
        })
        .collect();
    let most_outside = planes.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
    let tolerance = 1.0e-6 + 0.01 * hulls[hull].bound_radius;
    let mut best = (0u16, f64::NEG_INFINITY);
    for (f, &(before, now)) in planes.iter().enumerate() {
        if before >= most_outside - tolerance && before - now > best.1 {
            best = (f as u16, before - now);
        }
    }
    best.0
}

/// Rebuilds the hulls from the world's rigid bodies; returns, per particle, the
/// hull it belongs to (`u32::MAX` for none).
pub(crate) fn build_hulls(
    faces: &mut FaceContactSet,
    bodies: &crate::bodies::BodySet,
    particle_count: usize,
) -> Vec<u32> {
    let mut owner = vec![u32::MAX; particle_count];
    faces.hulls.clear();
    for id in bodies.rigid_ids() {
        let Some(body) = bodies.get(id) else { continue };
        let Some(rigid) = &body.rigid else { continue };
        if rigid.faces.is_empty() {
            continue;
        }
        let hull = faces.hulls.len() as u32;
        for &p in &body.particles {
            owner[p as usize] = hull;
        }
        faces.hulls.push(Hull {
            particles: body.particles.clone(),
            faces: rigid
                .faces
                .iter()
                .map(|f| {
                    let mut v = [0u32; 4];
                    for (k, &local) in f.vertices().iter().enumerate() {
                        v[k] = body.particles[local as usize];
                    }
                    (v, f.count)
                })
                .collect(),
            bound_radius: rigid.bound_radius,
        });
    }
    owner
}

/// Where the face-contact search looks and how it weighs.
pub(crate) struct FaceSearch<'a> {
    /// Per particle, its hull (`u32::MAX`: none).
    pub owner: &'a [u32],
    /// Particles with a radius (free ones are tested against hulls).
    pub spheres: &'a [u32],
    pub materials: &'a dyn Fn(usize) -> Material,
    pub margin: f64,
    pub up: DVec3,
    pub stack_mass_scaling: f64,
}

/// Face contacts of this substep: rigid corners and free spheres near a hull.
pub(crate) fn detect(
    particles: &Particles,
    faces: &mut FaceContactSet,
    search: &FaceSearch<'_>,
    grid: &mut super::grid::SpatialHash,
) {
    let FaceSearch {
        owner,
        spheres,
        materials,
        margin,
        up,
        stack_mass_scaling,
    } = *search;
    faces.contacts.clear();
    let pos = &particles.position;
    // Entries: hulls first, then free spheres; each a centre and a radius.
    let mut centres = Vec::with_capacity(faces.hulls.len() + spheres.len());
    let mut radii = Vec::with_capacity(centres.capacity());
    for hull in &faces.hulls {
        let sum = hull.particles.iter().fold(DVec3::ZERO, |acc, &p| {
            acc + (pos[p as usize] - pos[hull.particles[0] as usize])
        });
        centres.push(pos[hull.particles[0] as usize] + sum / hull.particles.len() as f64);
        radii.push(hull.bound_radius);
    }
    let free: Vec<u32> = spheres
        .iter()
        .copied()
        .filter(|&s| owner[s as usize] == u32::MAX)
        .collect();
    for &s in &free {
        centres.push(pos[s as usize]);
        radii.push(particles.radius[s as usize]);
    }
    let hull_count = faces.hulls.len();
    let largest = radii.iter().copied().fold(0.0, f64::max);
    let entries: Vec<u32> = (0..centres.len() as u32).collect();
    grid.build(&centres, &entries, 2.0 * largest * (1.0 + margin) + 1.0e-6);
    let mut found = Vec::new();
    // Stack mass scaling by the height of the two bodies' centres.
    let scale = |from: DVec3, to: DVec3| -> [f64; 2] {
        if stack_mass_scaling > 0.0 {
            let rise = (from - to).dot(up) * 0.5 * stack_mass_scaling;
            [rise.exp(), (-rise).exp()]
        } else {
            [1.0, 1.0]
        }
    };
    let test = |point: u32, hull: usize, weight_scale: [f64; 2], found: &mut Vec<FaceContact>| {
        let i = point as usize;
        if particles.inv_mass[i] == 0.0
            && faces.hulls[hull]
                .particles
                .iter()
                .all(|&q| particles.inv_mass[q as usize] == 0.0)
        {
            return;
        }
        let r = particles.radius[i];
        let reach = margin * (0.05 * faces.hulls[hull].bound_radius + r);
        let (_, now) = least_inside(&faces.hulls, hull, pos, pos[i], r);
        if now >= reach {
            return;
        }
        let face = entry_face(&faces.hulls, hull, pos, &particles.previous, i, r);
        let other = faces.hulls[hull].particles[0] as usize;
        found.push(FaceContact {
            particle: point,
            hull: hull as u32,
            face,
            material: materials(i).combine(&materials(other)),
            depth: 0.0,
            weight_scale,
        });
    };
    grid.for_each_pair(|[a, b], _| {
        let (a, b) = (a as usize, b as usize);
        if (centres[a] - centres[b]).length() > (radii[a] + radii[b]) * (1.0 + margin) {
            return;
        }
        match (a < hull_count, b < hull_count) {
            (true, true) => {
                for &p in &faces.hulls[a].particles {
                    test(p, b, scale(centres[a], centres[b]), &mut found);
                }
                for &p in &faces.hulls[b].particles {
                    test(p, a, scale(centres[b], centres[a]), &mut found);
                }
            }
            (true, false) => test(
                free[b - hull_count],
                a,
                scale(centres[b], centres[a]),
                &mut found,
            ),
            (false, true) => test(
                free[a - hull_count],
                b,
                scale(centres[a], centres[b]),
                &mut found,
            ),
            (false, false) => {}
        }
    });
    faces.contacts = found;
}
