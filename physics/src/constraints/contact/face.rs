//! Face contacts: a particle (a corner of a rigid body, or a sphere) that
//! entered a rigid body's hull (found by the narrow phase,
//! `collision/hulls.rs`) is pushed out through a face, the displacement shared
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

use glam::DVec3;

use crate::constraints::ConstraintSet;
use crate::material::Material;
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
    fn couple(&self, join: &mut dyn FnMut(u32, u32)) {
        // The hull's own particles are coupled by its rods.
        for c in &self.contacts {
            let face = &self.hulls[c.hull as usize].faces[c.face as usize];
            join(c.particle, face.0[0]);
        }
    }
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
