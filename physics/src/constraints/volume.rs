//! Volume preservation of a closed particle set: the enclosed volume `V` of a
//! closed, consistently wound triangle mesh (`Σ (a-o)·((b-o)×(c-o)) / 6`)
//! and/or of tetrahedra (`Σ (b-a)·((c-a)×(d-a)) / 6`), measured relative to a
//! member so it stays precise far from the origin, held at its rest volume.
//!
//! The projection moves every member along its mass-weighted volume gradient,
//! `d_i = s w_i ∇_i V` (the direction of the mass-weighted minimal
//! displacement, Müller et al. 2007): each vertex along its area-weighted
//! normal, as a gas pushes. The volume along that line is a cubic in `s`
//! (each triangle's and tetrahedron's term is a product of three moving
//! vectors), so one pass gives its four coefficients and the step that makes
//! the volume exactly the rest volume is a root of it: one projection, no
//! linearisation error, no overshoot. Where the cubic turns before reaching
//! the rest volume, the projection goes to the turning point, the most that
//! direction gives, and the next projection goes on from there.
//!
//! The seed scales the set uniformly about its barycentre instead (`∛(V₀/V)`).
//! That rule moves a member pressed against a floor or a plate into it as
//! much as a free one, and has no answer for a flat (zero-volume) mesh: a
//! balloon crushed under a plate lost all its volume, sent skin particles off
//! at 1,700 m/s and never re-inflated. Along the gradient a flat mesh still
//! has a direction (its two faces' normals point apart), and the push goes
//! where the balloon is free to bulge.
//!
//! Momentum: `Σ m_i d_i = s Σ ∇_i V = 0`, since the volume does not change
//! when the whole set translates. Immovable members (`w = 0`) do not move
//! (and, like a pin, take up what the others' push does not balance).

use glam::DVec3;

use super::coloring::{self, Batches};
use super::{ConstraintKind, ConstraintSet, JacobiSlots};
use crate::particles::Particles;
use crate::settings::ConstraintOrder;

/// One volume constraint: ranges into the set's flat member, triangle and
/// tetrahedron lists (corners as indices into the constraint's members), and
/// the rest volume.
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

/// The volume of one triangle's or tetrahedron's term along the line
/// `p + s d`, as the coefficients of `6 V(s)`, a cubic: the triple product of
/// three vectors moving as `x_k + s y_k`.
fn triple_product_cubic([x0, x1, x2]: [DVec3; 3], [y0, y1, y2]: [DVec3; 3]) -> [f64; 4] {
    [
        x0.dot(x1.cross(x2)),
        y0.dot(x1.cross(x2)) + x0.dot(y1.cross(x2)) + x0.dot(x1.cross(y2)),
        x0.dot(y1.cross(y2)) + y0.dot(x1.cross(y2)) + y0.dot(y1.cross(x2)),
        y0.dot(y1.cross(y2)),
    ]
}

/// The step `s` at which `c0 + c1 s + c2 s² + c3 s³` (with `c1 > 0`) reaches
/// `target`: its root nearest 0 on the side the target lies, where the cubic
/// is monotonic; if it turns before, the turning point.
fn step_to(c: [f64; 4], target: f64) -> f64 {
    let [c0, c1, c2, c3] = c;
    let f = |s: f64| ((c3 * s + c2) * s + c1) * s + c0 - target;
    let slope = |s: f64| (3.0 * c3 * s + 2.0 * c2) * s + c1;
    let side = (target - c0).signum();
    // The first turning point on that side: a root of the slope, 3c3 s² + 2c2 s + c1.
    let turn = {
        let (a, b) = (3.0 * c3, 2.0 * c2);
        let roots: [f64; 2] = if a == 0.0 {
            [-c1 / b, f64::NAN]
        } else {
            let disc = b * b - 4.0 * a * c1;
            if disc < 0.0 {
                [f64::NAN; 2]
            } else {
                // The numerically stable pair of roots.
                let q = -0.5 * (b + b.signum() * disc.sqrt());
                [q / a, c1 / q]
            }
        };
        roots
            .into_iter()
            .filter(|r| r.is_finite() && r * side > 0.0)
            .fold(f64::INFINITY, |m, r| m.min(r.abs()))
    };
    if side == 0.0 {
        return 0.0;
    }
    // Bracket the root in [0, far] within the monotonic part.
    let mut far = ((target - c0) / c1).abs();
    while f(far * side) * side < 0.0 && far < turn {
        far *= 2.0;
    }
    if far >= turn {
        far = turn;
        if f(far * side) * side < 0.0 {
            return far * side;
        }
    }
    // Newton, kept inside the bracket by bisection.
    let (mut lo, mut hi) = (0.0, far);
    let mut s = ((target - c0) / c1).abs().min(far);
    for _ in 0..60 {
        let value = f(s * side) * side;
        if value == 0.0 {
            break;
        }
        if value < 0.0 {
            lo = s;
        } else {
            hi = s;
        }
        let newton = s - value / slope(s * side);
        s = if newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        if hi - lo <= 1.0e-15 * hi {
            break;
        }
    }
    s * side
}

impl VolumeSet {
    /// Adds a constraint over `members` with its volume described by `triangles`
    /// and/or `tetrahedra` (particle indices, each among `members`).
    /// `rest_volume` must be positive.
    pub fn push(
        &mut self,
        members: &[u32],
        triangles: &[[u32; 3]],
        tetrahedra: &[[u32; 4]],
        rest_volume: f64,
    ) -> u32 {
        let local = |p: &u32| members.iter().position(|m| m == p).unwrap_or(0) as u32;
        let item = VolumeConstraint {
            members: (self.members.len() as u32, members.len() as u32),
            triangles: (self.triangles.len() as u32, triangles.len() as u32),
            tetrahedra: (self.tetrahedra.len() as u32, tetrahedra.len() as u32),
            rest_volume,
        };
        self.members.extend_from_slice(members);
        self.triangles
            .extend(triangles.iter().map(|t| t.each_ref().map(local)));
        self.tetrahedra
            .extend(tetrahedra.iter().map(|t| t.each_ref().map(local)));
        self.items.push(item);
        (self.items.len() - 1) as u32
    }

    pub fn constraints(&self) -> &[VolumeConstraint] {
        &self.items
    }

    /// The current volume of constraint `index` (insertion order).
    pub fn volume(&self, index: usize, particles: &Particles) -> f64 {
        let item = &self.items[index];
        let members = range(&self.members, item.members);
        let origin = particles.position[members[0] as usize];
        let at = |k: u32| particles.position[members[k as usize] as usize] - origin;
        let mut six_v = 0.0;
        for t in range(&self.triangles, item.triangles) {
            six_v += at(t[0]).dot(at(t[1]).cross(at(t[2])));
        }
        for t in range(&self.tetrahedra, item.tetrahedra) {
            let a = at(t[0]);
            six_v += (at(t[1]) - a).dot((at(t[2]) - a).cross(at(t[3]) - a));
        }
        six_v / 6.0
    }

    /// Writes each member's displacement for one projection into `out` and
    /// returns the violation (the largest displacement, m).
    fn displacements(
        &self,
        item: &VolumeConstraint,
        particles: &Particles,
        out: &mut [DVec3],
    ) -> f64 {
        let w = &particles.inv_mass;
        let members = range(&self.members, item.members);
        let triangles = range(&self.triangles, item.triangles);
        let tetrahedra = range(&self.tetrahedra, item.tetrahedra);
        let origin = particles.position[members[0] as usize];
        let at = |k: u32| particles.position[members[k as usize] as usize] - origin;
        // 6 ∇_i V into `out`, and 6 V.
        out.iter_mut().for_each(|d| *d = DVec3::ZERO);
        let mut six_v = 0.0;
        for &[a, b, c] in triangles {
            let (pa, pb, pc) = (at(a), at(b), at(c));
            six_v += pa.dot(pb.cross(pc));
            out[a as usize] += pb.cross(pc);
            out[b as usize] += pc.cross(pa);
            out[c as usize] += pa.cross(pb);
        }
        for &[a, b, c, d] in tetrahedra {
            let o = at(a);
            let (e1, e2, e3) = (at(b) - o, at(c) - o, at(d) - o);
            six_v += e1.dot(e2.cross(e3));
            let (gb, gc, gd) = (e2.cross(e3), e3.cross(e1), e1.cross(e2));
            out[b as usize] += gb;
            out[c as usize] += gc;
            out[d as usize] += gd;
            out[a as usize] -= gb + gc + gd;
        }
        // The direction: the mass-weighted gradient.
        for (&i, d) in members.iter().zip(out.iter_mut()) {
            *d *= w[i as usize];
        }
        // 6 V along p + s d, a cubic.
        let mut cubic = [0.0; 4];
        let mut add = |terms: [f64; 4]| {
            for (c, t) in cubic.iter_mut().zip(terms) {
                *c += t;
            }
        };
        for &[a, b, c] in triangles {
            add(triple_product_cubic(
                [at(a), at(b), at(c)],
                [out[a as usize], out[b as usize], out[c as usize]],
            ));
        }
        for &[a, b, c, d] in tetrahedra {
            let (o, y) = (at(a), out[a as usize]);
            add(triple_product_cubic(
                [at(b) - o, at(c) - o, at(d) - o],
                [
                    out[b as usize] - y,
                    out[c as usize] - y,
                    out[d as usize] - y,
                ],
            ));
        }
        let target = 6.0 * item.rest_volume;
        cubic[0] = six_v;
        if !(cubic[1] > 0.0) {
            // No direction changes the volume (every member immovable, or all
            // in one point): left alone; report the missing volume's length.
            out.iter_mut().for_each(|d| *d = DVec3::ZERO);
            return ((target - six_v).abs() / 6.0).cbrt();
        }
        let s = step_to(cubic, target);
        out.iter_mut()
            .map(|d| {
                *d *= s;
                d.length()
            })
            .fold(0.0, f64::max)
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

/// Signed volume of `triangles` plus `tetrahedra` (particle indices),
/// measured relative to particle `origin` so that it stays precise far from
/// the world origin.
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
    fn jacobi_slots(&self, out: &mut JacobiSlots) {
        for &i in &self.batches.order {
            out.push(
                range(&self.members, self.items[i as usize].members)
                    .iter()
                    .copied(),
            );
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
