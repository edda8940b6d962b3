//! Volume preservation of a closed particle set, the seed's way: measure the
//! current volume `V`, then scale the set uniformly about its mass-weighted
//! barycenter by `s = ∛(V₀ / V)`, which makes the volume exactly `V₀` (volume
//! scales with `s³`).
//!
//! This is not the minimal-displacement projection (that would push each vertex
//! along its area-weighted normal); it is the seed's rule, kept because it keeps
//! the shape and cannot fold the mesh. The mass-weighted barycenter is what
//! keeps momentum: `Σ m_i d_i = (s - 1) Σ m_i (p_i - c) = 0`. Immovable members
//! have infinite mass, so the barycenter is theirs (their mean when several) and
//! only the movable members are scaled.
//!
//! Volume comes from a closed, consistently wound triangle mesh
//! (`V = Σ (a-o)·((b-o)×(c-o)) / 6`) or from tetrahedra
//! (`Σ (b-a)·((c-a)×(d-a)) / 6`), measured relative to a member so it stays
//! precise far from the origin. A set whose volume is zero or inverted has no
//! scale that fixes it and is left alone that projection; one projection scales
//! by at most [`MAX_SCALE`] (or `1 / MAX_SCALE`) so a nearly flat mesh cannot
//! explode in one step.

use glam::DVec3;

use super::coloring::{self, Batches};
use super::{ConstraintKind, ConstraintSet};
use crate::particles::Particles;
use crate::settings::ConstraintOrder;

pub const MAX_SCALE: f64 = 2.0;

/// One volume constraint: ranges into the set's flat member, triangle and
/// tetrahedron lists, and the rest volume.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VolumeConstraint {
    pub members: (u32, u32),
    pub triangles: (u32, u32),
    pub tetrahedra: (u32, u32),
    pub rest_volume: f64,
}

#[derive(Debug, Default)]
pub struct VolumeSet {
    pub(crate) members: Vec<u32>,
    pub(crate) triangles: Vec<[u32; 3]>,
    pub(crate) tetrahedra: Vec<[u32; 4]>,
    pub(crate) items: Vec<VolumeConstraint>,
    batches: Batches,
}

fn range<T>(list: &[T], (start, len): (u32, u32)) -> &[T] {
    &list[start as usize..(start + len) as usize]
}

impl VolumeSet {
    /// Adds a constraint over `members` with its volume described by `triangles`
    /// and/or `tetrahedra` (particle indices). `rest_volume` must be positive.
    pub fn push(
        &mut self,
        members: &[u32],
        triangles: &[[u32; 3]],
        tetrahedra: &[[u32; 4]],
        rest_volume: f64,
    ) -> u32 {
        let item = VolumeConstraint {
            members: (self.members.len() as u32, members.len() as u32),
            triangles: (self.triangles.len() as u32, triangles.len() as u32),
            tetrahedra: (self.tetrahedra.len() as u32, tetrahedra.len() as u32),
            rest_volume,
        };
        self.members.extend_from_slice(members);
        self.triangles.extend_from_slice(triangles);
        self.tetrahedra.extend_from_slice(tetrahedra);
        self.items.push(item);
        (self.items.len() - 1) as u32
    }

    pub fn constraints(&self) -> &[VolumeConstraint] {
        &self.items
    }

    /// The current volume of constraint `index` (insertion order).
    pub fn volume(&self, index: usize, particles: &Particles) -> f64 {
        let item = &self.items[index];
        measure_volume(self, item, &particles.position)
    }

    fn displacements(
        &self,
        item: &VolumeConstraint,
        particles: &Particles,
        out: &mut [DVec3],
    ) -> f64 {
        let pos = &particles.position;
        let w = &particles.inv_mass;
        let members = range(&self.members, item.members);
        let volume = measure_volume(self, item, pos);
        let origin = pos[members[0] as usize];
        // Barycenter: immovable members if any, else mass-weighted movable ones.
        let (mut fixed_sum, mut fixed_count) = (DVec3::ZERO, 0usize);
        let (mut sum, mut mass) = (DVec3::ZERO, 0.0);
        for &i in members {
            let i = i as usize;
            if w[i] == 0.0 {
                fixed_sum += pos[i] - origin;
                fixed_count += 1;
            } else {
                sum += (pos[i] - origin) / w[i];
                mass += 1.0 / w[i];
            }
        }
        let center = if fixed_count > 0 {
            origin + fixed_sum / fixed_count as f64
        } else {
            origin + sum / mass
        };
        let reach = members
            .iter()
            .map(|&i| (pos[i as usize] - center).length())
            .fold(0.0, f64::max);
        if !(volume > item.rest_volume * 1.0e-9) || fixed_count == members.len() {
            out.iter_mut().for_each(|d| *d = DVec3::ZERO);
            // Degenerate: report the length scale of the missing volume.
            return if volume > 0.0 {
                0.0
            } else {
                item.rest_volume.cbrt()
            };
        }
        let exact = (item.rest_volume / volume).cbrt();
        let scale = exact.clamp(1.0 / MAX_SCALE, MAX_SCALE);
        for (&i, d) in members.iter().zip(out.iter_mut()) {
            let i = i as usize;
            *d = if w[i] > 0.0 {
                (pos[i] - center) * (scale - 1.0)
            } else {
                DVec3::ZERO
            };
        }
        (exact - 1.0).abs() * reach
    }

    fn project(&self, index: usize, particles: &mut Particles) -> f64 {
        let item = self.items[index];
        let members = range(&self.members, item.members);
        let mut d = vec![DVec3::ZERO; members.len()];
        let violation = self.displacements(&item, particles, &mut d);
        for (&i, d) in members.iter().zip(d) {
            particles.position[i as usize] += d;
        }
        violation
    }
}

fn measure_volume(set: &VolumeSet, item: &VolumeConstraint, pos: &[DVec3]) -> f64 {
    mesh_volume(
        pos,
        range(&set.members, item.members)[0],
        range(&set.triangles, item.triangles),
        range(&set.tetrahedra, item.tetrahedra),
    )
}

/// Signed volume of `triangles` plus `tetrahedra`, measured relative to particle
/// `origin` so that it stays precise far from the world origin.
pub(crate) fn mesh_volume(
    pos: &[DVec3],
    origin: u32,
    triangles: &[[u32; 3]],
    tetrahedra: &[[u32; 4]],
) -> f64 {
    let origin = pos[origin as usize];
    let at = |i: u32| pos[i as usize] - origin;
    let mut six_v = 0.0;
    for t in triangles {
        six_v += at(t[0]).dot(at(t[1]).cross(at(t[2])));
    }
    for t in tetrahedra {
        let a = at(t[0]);
        six_v += (at(t[1]) - a).dot((at(t[2]) - a).cross(at(t[3]) - a));
    }
    six_v / 6.0
}

impl ConstraintSet for VolumeSet {
    fn name(&self) -> &'static str {
        ConstraintKind::Volume.name()
    }
    fn len(&self) -> usize {
        self.items.len()
    }
    fn prepare(&mut self, particles: &Particles, order: ConstraintOrder) {
        let inv_mass = &particles.inv_mass;
        self.batches = match order {
            ConstraintOrder::Batched => coloring::color(
                self.items.len(),
                particles.len(),
                |p| inv_mass[p as usize] > 0.0,
                |i, f| {
                    range(&self.members, self.items[i].members)
                        .iter()
                        .for_each(|&p| f(p))
                },
            ),
            _ => Batches::sequential(self.items.len()),
        };
    }
    fn couple(&self, join: &mut dyn FnMut(u32, u32)) {
        for item in &self.items {
            super::couple_chain(range(&self.members, item.members), join);
        }
    }
    fn project_all(&mut self, particles: &mut Particles) -> f64 {
        self.batches
            .order
            .iter()
            .map(|&i| self.project(i as usize, particles))
            .fold(0.0, f64::max)
    }
    fn project_one(&mut self, index: usize, particles: &mut Particles) -> f64 {
        self.project(self.batches.order[index] as usize, particles)
    }
    fn violation(&self, index: usize, particles: &Particles) -> f64 {
        let item = self.items[self.batches.order[index] as usize];
        let mut d = vec![DVec3::ZERO; item.members.1 as usize];
        self.displacements(&item, particles, &mut d)
    }
    fn jacobi_slots(&self, out: &mut Vec<u32>) {
        for &i in &self.batches.order {
            out.extend_from_slice(range(&self.members, self.items[i as usize].members));
        }
    }
    fn jacobi_corrections(&self, particles: &Particles, out: &mut [DVec3]) -> f64 {
        let mut offset = 0;
        let mut largest = 0.0f64;
        for &i in &self.batches.order {
            let item = self.items[i as usize];
            let n = item.members.1 as usize;
            largest =
                largest.max(self.displacements(&item, particles, &mut out[offset..offset + n]));
            offset += n;
        }
        largest
    }
}
