//! Face contacts: a particle (a corner of a rigid body, or a sphere) that enters
//! a rigid body's hull is pushed out through a face, the displacement shared
//! between the particle and the face's vertices by their weights, as in
//! Jakobsen, "Advanced Character Physics" (2001).
//!
//! Derivation. For a face with unit normal `n` through its vertices `q_k`, and
//! `x = Σ β_k q_k` the point under `p` (barycentric weights `β`), the constraint
//! is `C = (p - x)·n - r >= 0`. Its gradients are `n` for `p` and `-β_k n` for
//! `q_k` (the face's turning is neglected: exact for translation, first order
//! otherwise), so the mass-weighted minimal displacement is
//! `Δp = w_p λ n`, `Δq_k = -w_k β_k λ n` with `λ = -C / (w_p + Σ β_k² w_k)`.
//! Friction acts on the relative tangential motion of `p` and `x`, distributed
//! the same way.
//!
//! Edge–edge crossings of two boxes are not detected (only points in hulls); the
//! face chosen is the one the particle was most outside of at the start of the
//! substep (the one it came through).

use glam::DVec3;

use super::material::Material;
use crate::constraints::ConstraintSet;
use crate::math::normalize_or;
use crate::particles::Particles;
use crate::settings::ConstraintOrder;

/// A rigid hull in world particle indices.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Hull {
    pub particles: Vec<u32>,
    /// Faces as up to 4 world particle indices (count in the second field).
    pub faces: Vec<([u32; 4], u8)>,
    pub bound_radius: f64,
}

/// A particle inside (or about to enter) a hull.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaceContact {
    pub particle: u32,
    pub hull: u32,
    pub face: u16,
    pub material: Material,
    pub depth: f64,
    /// Factors on the inverse masses of the particle and of the face's vertices
    /// (stack mass scaling by body height); `[1, 1]` when off.
    pub weight_scale: [f64; 2],
}

/// A face's plane: unit outward normal (Newell's method) and centroid.
#[inline]
pub(crate) fn face_plane(pos: &[DVec3], face: &([u32; 4], u8)) -> (DVec3, DVec3) {
    let count = face.1 as usize;
    let vertices = &face.0[..count];
    let origin = pos[vertices[0] as usize];
    let mut normal = DVec3::ZERO;
    let mut centroid = DVec3::ZERO;
    for k in 0..count {
        let a = pos[vertices[k] as usize] - origin;
        let b = pos[vertices[(k + 1) % count] as usize] - origin;
        normal += a.cross(b);
        centroid += a;
    }
    (
        normalize_or(normal, DVec3::Y),
        origin + centroid / count as f64,
    )
}

/// Barycentric weights of `x` (on the face plane) over the face's vertices,
/// clamped to the face: a triangle directly, a quad by the half it falls in.
fn weights(pos: &[DVec3], face: &([u32; 4], u8), x: DVec3) -> [f64; 4] {
    let v = |k: usize| pos[face.0[k] as usize];
    let tri = |a: DVec3, b: DVec3, c: DVec3| -> [f64; 3] {
        let (e0, e1, e2) = (b - a, c - a, x - a);
        let (d00, d01, d11) = (e0.dot(e0), e0.dot(e1), e1.dot(e1));
        let (d20, d21) = (e2.dot(e0), e2.dot(e1));
        let det = d00 * d11 - d01 * d01;
        if det.abs() <= f64::MIN_POSITIVE {
            return [1.0 / 3.0; 3];
        }
        let wb = ((d11 * d20 - d01 * d21) / det).clamp(0.0, 1.0);
        let wc = ((d00 * d21 - d01 * d20) / det).clamp(0.0, 1.0);
        let sum = (wb + wc).max(1.0);
        let (wb, wc) = (wb / sum, wc / sum);
        [1.0 - wb - wc, wb, wc]
    };
    if face.1 == 3 {
        let w = tri(v(0), v(1), v(2));
        [w[0], w[1], w[2], 0.0]
    } else {
        // Split along the 0–2 diagonal; pick the half on x's side of it.
        let (a, c) = (v(0), v(2));
        let side = (c - a).cross(x - a).dot((c - a).cross(v(1) - a));
        if side >= 0.0 {
            let w = tri(a, v(1), c);
            [w[0], w[1], w[2], 0.0]
        } else {
            let w = tri(a, c, v(3));
            [w[0], 0.0, w[1], w[2]]
        }
    }
}

/// The substep's face contacts and the hulls they refer to.
#[derive(Debug, Default)]
pub struct FaceContactSet {
    pub(crate) hulls: Vec<Hull>,
    pub(crate) contacts: Vec<FaceContact>,
}

impl FaceContactSet {
    pub fn contacts(&self) -> &[FaceContact] {
        &self.contacts
    }

    /// Signed distance of `p` (radius `r`) to each face; returns the face with
    /// the largest (least inside), and that distance.
    pub(crate) fn least_inside(&self, hull: usize, pos: &[DVec3], p: DVec3, r: f64) -> (u16, f64) {
        let mut best = (0u16, f64::NEG_INFINITY);
        for (f, face) in self.hulls[hull].faces.iter().enumerate() {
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
    fn entry_face(&self, hull: usize, pos: &[DVec3], previous: &[DVec3], i: usize, r: f64) -> u16 {
        let planes: Vec<(f64, f64)> = self.hulls[hull]
            .faces
            .iter()
            .map(|face| {
                let (n, c) = face_plane(pos, face);
                ((previous[i] - c).dot(n) - r, (pos[i] - c).dot(n) - r)
            })
            .collect();
        let most_outside = planes.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
        let tolerance = 1.0e-6 + 0.01 * self.hulls[hull].bound_radius;
        let mut best = (0u16, f64::NEG_INFINITY);
        for (f, &(before, now)) in planes.iter().enumerate() {
            if before >= most_outside - tolerance && before - now > best.1 {
                best = (f as u16, before - now);
            }
        }
        best.0
    }

    fn project(&self, c: &mut FaceContact, particles: &mut Particles) -> f64 {
        let face = self.hulls[c.hull as usize].faces[c.face as usize];
        let i = c.particle as usize;
        let pos = &particles.position;
        let (n, centre) = face_plane(pos, &face);
        let error = (pos[i] - centre).dot(n) - particles.radius[i];
        if error >= 0.0 {
            return 0.0;
        }
        let x = pos[i] - n * (error + particles.radius[i]);
        let beta = weights(pos, &face, x);
        let count = face.1 as usize;
        let [point_scale, face_scale] = c.weight_scale;
        let wp = particles.inv_mass[i] * point_scale;
        let wq = |q: usize| particles.inv_mass[q] * face_scale;
        let mut denominator = wp;
        for k in 0..count {
            denominator += beta[k] * beta[k] * wq(face.0[k] as usize);
        }
        if denominator <= 0.0 {
            return 0.0;
        }
        let lambda = -error / denominator;
        particles.position[i] += n * (wp * lambda);
        for k in 0..count {
            let q = face.0[k] as usize;
            particles.position[q] -= n * (wq(q) * beta[k] * lambda);
        }
        c.depth -= error;
        // Friction on the motion of p relative to the face point under it.
        let mut relative = particles.position[i] - particles.previous[i];
        for k in 0..count {
            let q = face.0[k] as usize;
            relative -= (particles.position[q] - particles.previous[q]) * beta[k];
        }
        let cancel = c.material.friction_correction(relative, n, c.depth, -error) / denominator;
        if cancel != DVec3::ZERO {
            particles.position[i] -= cancel * wp;
            for k in 0..count {
                let q = face.0[k] as usize;
                particles.position[q] += cancel * (wq(q) * beta[k]);
            }
        }
        -error
    }
}

impl ConstraintSet for FaceContactSet {
    fn name(&self) -> &'static str {
        "face_contact"
    }
    fn len(&self) -> usize {
        self.contacts.len()
    }
    fn prepare(&mut self, _particles: &Particles, _order: ConstraintOrder) {}
    fn project_all(&mut self, particles: &mut Particles) -> f64 {
        let mut largest = 0.0f64;
        for k in 0..self.contacts.len() {
            let mut c = self.contacts[k];
            largest = largest.max(self.project(&mut c, particles));
            self.contacts[k] = c;
        }
        largest
    }
    fn project_one(&mut self, index: usize, particles: &mut Particles) -> f64 {
        let mut c = self.contacts[index];
        let violation = self.project(&mut c, particles);
        self.contacts[index] = c;
        violation
    }
    fn violation(&self, index: usize, particles: &Particles) -> f64 {
        let c = &self.contacts[index];
        let face = &self.hulls[c.hull as usize].faces[c.face as usize];
        let (n, centre) = face_plane(&particles.position, face);
        let i = c.particle as usize;
        (particles.radius[i] - (particles.position[i] - centre).dot(n)).max(0.0)
    }
    fn jacobi_slots(&self, out: &mut Vec<u32>) {
        for c in &self.contacts {
            out.push(c.particle);
            let face = &self.hulls[c.hull as usize].faces[c.face as usize];
            out.extend_from_slice(&face.0[..face.1 as usize]);
        }
    }
    fn jacobi_corrections(&self, particles: &Particles, out: &mut [DVec3]) -> f64 {
        let mut largest = 0.0f64;
        let mut offset = 0;
        let pos = &particles.position;
        for c in &self.contacts {
            let face = self.hulls[c.hull as usize].faces[c.face as usize];
            let count = face.1 as usize;
            let slots = &mut out[offset..offset + 1 + count];
            offset += 1 + count;
            slots.iter_mut().for_each(|s| *s = DVec3::ZERO);
            let i = c.particle as usize;
            let (n, centre) = face_plane(pos, &face);
            let error = (pos[i] - centre).dot(n) - particles.radius[i];
            if error >= 0.0 {
                continue;
            }
            let beta = weights(pos, &face, pos[i] - n * (error + particles.radius[i]));
            let [point_scale, face_scale] = c.weight_scale;
            let wp = particles.inv_mass[i] * point_scale;
            let mut denominator = wp;
            for k in 0..count {
                denominator +=
                    beta[k] * beta[k] * particles.inv_mass[face.0[k] as usize] * face_scale;
            }
            if denominator <= 0.0 {
                continue;
            }
            let lambda = -error / denominator;
            slots[0] = n * (wp * lambda);
            for k in 0..count {
                slots[1 + k] =
                    -n * (particles.inv_mass[face.0[k] as usize] * face_scale * beta[k] * lambda);
            }
            largest = largest.max(-error);
        }
        largest
    }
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
        let (_, now) = faces.least_inside(hull, pos, pos[i], r);
        if now >= reach {
            return;
        }
        let face = faces.entry_face(hull, pos, &particles.previous, i, r);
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
