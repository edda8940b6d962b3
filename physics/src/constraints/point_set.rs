//! Coplanarity and collinearity of N particles.
//!
//! Derivation (coplanar). Minimise `Σ m_i |d_i|²` subject to all `p_i + d_i`
//! lying on one plane. For a fixed plane the best `d_i` is the orthogonal
//! projection onto it, costing `Σ m_i ((p_i - c)·n)²`; over all planes this is
//! weighted total least squares: the optimal plane passes through the
//! mass-weighted centroid `c` and its normal `n` is the eigenvector of the
//! smallest eigenvalue of the scatter `S = Σ m_i (p_i - c)(p_i - c)ᵀ`
//! (`nᵀ S n` is the cost). With immovable particles the plane must contain them:
//! one fixes `c` at it (normal still the smallest eigenvector of S about `c`);
//! two fix a line `t` through the plane, so `n` is the smallest eigenvector of
//! S restricted to the plane perpendicular to `t`; three or more fix the plane.
//!
//! Collinear is the same with a line: through `c`, along the eigenvector of the
//! largest eigenvalue (it maximises the kept part `tᵀ S t`), each particle
//! projected onto it; one immovable particle fixes `c`, two or more fix the line.
//!
//! Both are exact closed forms: one projection satisfies the constraint.

use std::marker::PhantomData;

use glam::{DMat3, DVec3};

use super::coloring::{self, Batches};
use super::{ConstraintKind, ConstraintSet, JacobiSlots};
use crate::math::{normalize_or, symmetric_eigen};
use crate::particles::Particles;
use crate::settings::ConstraintOrder;

/// Which shape a point set is held to.
pub trait PointSetKind: std::fmt::Debug + Send + Sync + 'static {
    const KIND: ConstraintKind;
    /// Fewer points than this satisfy the constraint trivially.
    const MIN_POINTS: usize;
    /// Writes the displacement of every point; returns the violation (m).
    fn displacements(points: &[DVec3], inv_mass: &[f64], out: &mut [DVec3]) -> f64;
}

#[derive(Debug, Clone, Copy, Default)]
pub struct Coplanar;
#[derive(Debug, Clone, Copy, Default)]
pub struct Collinear;

/// The mass-weighted scatter of the movable points about `center`.
fn scatter(points: &[DVec3], inv_mass: &[f64], center: DVec3) -> DMat3 {
    let mut s = DMat3::ZERO;
    for (&p, &w) in points.iter().zip(inv_mass) {
        if w > 0.0 {
            let r = p - center;
            let m = 1.0 / w;
            s += DMat3::from_cols(r * (r.x * m), r * (r.y * m), r * (r.z * m));
        }
    }
    s
}

/// Mass-weighted centroid of the movable points.
fn centroid(points: &[DVec3], inv_mass: &[f64]) -> DVec3 {
    let (mut sum, mut mass) = (DVec3::ZERO, 0.0);
    let origin = points[0];
    for (&p, &w) in points.iter().zip(inv_mass) {
        let m = 1.0 / w;
        sum += (p - origin) * m;
        mass += m;
    }
    origin + sum / mass
}

/// The unweighted centroid and scatter of the immovable points.
fn fixed_frame(fixed: &[DVec3]) -> (DVec3, [f64; 3], [DVec3; 3]) {
    let center = fixed
        .iter()
        .fold(DVec3::ZERO, |acc, &p| acc + (p - fixed[0]))
        / fixed.len() as f64
        + fixed[0];
    let ones = vec![1.0; fixed.len()];
    let (values, vectors) = symmetric_eigen(scatter(fixed, &ones, center));
    (center, values, vectors)
}

/// The unit vector in span(e1, e2) minimising `xᵀ S x`.
fn smallest_in_plane(s: DMat3, e1: DVec3, e2: DVec3) -> DVec3 {
    let (a, b, d) = (e1.dot(s * e1), e1.dot(s * e2), e2.dot(s * e2));
    let half_gap = (((a - d) * 0.5).powi(2) + b * b).sqrt();
    let lambda = (a + d) * 0.5 - half_gap;
    let (x1, y1) = (b, lambda - a);
    let (x2, y2) = (lambda - d, b);
    let (x, y) = if x1 * x1 + y1 * y1 >= x2 * x2 + y2 * y2 {
        (x1, y1)
    } else {
        (x2, y2)
    };
    if x * x + y * y <= f64::MIN_POSITIVE {
        if a <= d { e1 } else { e2 }
    } else {
        normalize_or(e1 * x + e2 * y, e1)
    }
}

impl PointSetKind for Coplanar {
    const KIND: ConstraintKind = ConstraintKind::Coplanar;
    const MIN_POINTS: usize = 4;
    fn displacements(points: &[DVec3], inv_mass: &[f64], out: &mut [DVec3]) -> f64 {
        let fixed: Vec<DVec3> = points
            .iter()
            .zip(inv_mass)
            .filter(|(_, w)| **w == 0.0)
            .map(|(p, _)| *p)
            .collect();
        let (center, normal) = match fixed.len() {
            0 => {
                let c = centroid(points, inv_mass);
                (c, symmetric_eigen(scatter(points, inv_mass, c)).1[0])
            }
            1 => (
                fixed[0],
                symmetric_eigen(scatter(points, inv_mass, fixed[0])).1[0],
            ),
            _ => {
                let (c, values, vectors) = fixed_frame(&fixed);
                if values[2] <= 1e-24 {
                    // All immovable points coincide: they fix only a point.
                    (c, symmetric_eigen(scatter(points, inv_mass, c)).1[0])
                } else if values[1] <= 1e-24 * values[2].max(1.0) {
                    // They fix a line through the plane.
                    let t = vectors[2];
                    let e1 = t.any_orthonormal_vector();
                    let e2 = t.cross(e1);
                    (c, smallest_in_plane(scatter(points, inv_mass, c), e1, e2))
                } else {
                    (c, vectors[0])
                }
            }
        };
        let mut violation = 0.0f64;
        for ((&p, &w), d) in points.iter().zip(inv_mass).zip(out.iter_mut()) {
            let distance = (p - center).dot(normal);
            violation = violation.max(distance.abs());
            *d = if w > 0.0 {
                -normal * distance
            } else {
                DVec3::ZERO
            };
        }
        violation
    }
}

impl PointSetKind for Collinear {
    const KIND: ConstraintKind = ConstraintKind::Collinear;
    const MIN_POINTS: usize = 3;
    fn displacements(points: &[DVec3], inv_mass: &[f64], out: &mut [DVec3]) -> f64 {
        let fixed: Vec<DVec3> = points
            .iter()
            .zip(inv_mass)
            .filter(|(_, w)| **w == 0.0)
            .map(|(p, _)| *p)
            .collect();
        let (center, direction) = match fixed.len() {
            0 => {
                let c = centroid(points, inv_mass);
                (c, symmetric_eigen(scatter(points, inv_mass, c)).1[2])
            }
            1 => (
                fixed[0],
                symmetric_eigen(scatter(points, inv_mass, fixed[0])).1[2],
            ),
            _ => {
                let (c, values, vectors) = fixed_frame(&fixed);
                if values[2] <= 1e-24 {
                    (c, symmetric_eigen(scatter(points, inv_mass, c)).1[2])
                } else {
                    (c, vectors[2])
                }
            }
        };
        let mut violation = 0.0f64;
        for ((&p, &w), d) in points.iter().zip(inv_mass).zip(out.iter_mut()) {
            let r = p - center;
            let offset = direction * r.dot(direction) - r;
            violation = violation.max(offset.length());
            *d = if w > 0.0 { offset } else { DVec3::ZERO };
        }
        violation
    }
}

/// All constraints of one point-set kind; members stored flat.
#[derive(Debug, Default)]
pub struct PointSetSet<K> {
    pub(crate) members: Vec<u32>,
    /// `(start, len)` of each constraint's members, in insertion order.
    pub(crate) ranges: Vec<(u32, u32)>,
    batches: Batches,
    kind: PhantomData<K>,
}

impl<K: PointSetKind> PointSetSet<K> {
    pub fn new() -> Self {
        Self {
            members: Vec::new(),
            ranges: Vec::new(),
            batches: Batches::default(),
            kind: PhantomData,
        }
    }

    pub fn push(&mut self, members: &[u32]) -> u32 {
        self.ranges
            .push((self.members.len() as u32, members.len() as u32));
        self.members.extend_from_slice(members);
        (self.ranges.len() - 1) as u32
    }

    fn members_of(&self, index: usize) -> &[u32] {
        let (start, len) = self.ranges[index];
        &self.members[start as usize..(start + len) as usize]
    }

    fn compute(&self, index: usize, particles: &Particles, out: &mut [DVec3]) -> f64 {
        let members = self.members_of(index);
        if members.len() < K::MIN_POINTS {
            out.iter_mut().for_each(|d| *d = DVec3::ZERO);
            return 0.0;
        }
        let points: Vec<DVec3> = members
            .iter()
            .map(|&i| particles.position[i as usize])
            .collect();
        let weights: Vec<f64> = members
            .iter()
            .map(|&i| particles.inv_mass[i as usize])
            .collect();
        K::displacements(&points, &weights, out)
    }

    fn project(&self, index: usize, particles: &mut Particles) -> f64 {
        let mut d = vec![DVec3::ZERO; self.members_of(index).len()];
        let violation = self.compute(index, particles, &mut d);
        for (&i, d) in self.members_of(index).iter().zip(d) {
            particles.position[i as usize] += d;
        }
        violation
    }
}

impl<K: PointSetKind> ConstraintSet for PointSetSet<K> {
    fn name(&self) -> &'static str {
        K::KIND.name()
    }
    fn len(&self) -> usize {
        self.ranges.len()
    }
    fn prepare(&mut self, particles: &Particles, order: ConstraintOrder) {
        let inv_mass = &particles.inv_mass;
        self.batches = match order {
            ConstraintOrder::Batched => coloring::color(
                self.ranges.len(),
                particles.len(),
                |p| inv_mass[p as usize] > 0.0,
                |i, f| self.members_of(i).iter().for_each(|&p| f(p)),
            ),
            _ => Batches::sequential(self.ranges.len()),
        };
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
        let index = self.batches.order[index] as usize;
        let mut d = vec![DVec3::ZERO; self.members_of(index).len()];
        self.compute(index, particles, &mut d)
    }
    fn jacobi_slots(&self, out: &mut JacobiSlots) {
        for &i in &self.batches.order {
            out.push(self.members_of(i as usize).iter().copied());
        }
    }
    fn jacobi_corrections(&self, particles: &Particles, out: &mut [DVec3]) -> f64 {
        let mut offset = 0;
        let mut largest = 0.0f64;
        for &i in &self.batches.order {
            let n = self.members_of(i as usize).len();
            largest =
                largest.max(self.compute(i as usize, particles, &mut out[offset..offset + n]));
            offset += n;
        }
        largest
    }
}
