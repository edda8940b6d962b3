//! Half-spaces: "stay on the positive side of this plane", `(p - q)·n >= r`.
//!
//! Derivation (the seed's "don't sink under this plane"): minimise `m |d|²`
//! subject to `(p + d - q)·n >= r`. When `s = (p - q)·n - r < 0` the nearest
//! feasible point is the orthogonal projection, `d = -s n`; when `s >= 0` the
//! constraint holds and `d = 0`. `r` is the particle's radius, so a sphere rests
//! on the plane rather than half in it; with radius 0 this is exactly the seed's
//! rule (and `y >= 0` is the plane `q = 0`, `n = +y`).

use glam::DVec3;

use super::{ConstraintKind, ConstraintSet};
use crate::particles::Particles;
use crate::settings::ConstraintOrder;

/// A stable handle to a half-space.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PlaneId(pub u32);

/// A plane through `point` with unit `normal`; the allowed side is along `normal`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfSpace {
    pub point: DVec3,
    pub normal: DVec3,
}

/// Which particles a half-space applies to.
#[derive(Debug, Clone, PartialEq)]
pub enum PlaneTargets {
    All,
    Particles(Vec<u32>),
}

/// Half-spaces and, after `prepare`, the flat list of (plane, particle) members.
#[derive(Debug, Default)]
pub struct PlaneSet {
    pub(crate) planes: Vec<(HalfSpace, PlaneTargets)>,
    members: Vec<(u32, u32)>,
}

impl PlaneSet {
    pub fn planes(&self) -> impl Iterator<Item = &HalfSpace> {
        self.planes.iter().map(|(plane, _)| plane)
    }
}

#[inline(always)]
fn depth(plane: &HalfSpace, p: DVec3, radius: f64) -> f64 {
    (p - plane.point).dot(plane.normal) - radius
}

impl PlaneSet {
    #[inline(always)]
    fn project_member(&self, member: (u32, u32), particles: &mut Particles) -> f64 {
        let plane = &self.planes[member.0 as usize].0;
        let i = member.1 as usize;
        let s = depth(plane, particles.position[i], particles.radius[i]);
        if s < 0.0 {
            if particles.inv_mass[i] > 0.0 {
                particles.position[i] -= plane.normal * s;
            }
            -s
        } else {
            0.0
        }
    }
}

impl ConstraintSet for PlaneSet {
    fn name(&self) -> &'static str {
        ConstraintKind::Plane.name()
    }
    fn len(&self) -> usize {
        self.members.len()
    }
    fn prepare(&mut self, particles: &Particles, _order: ConstraintOrder) {
        self.members.clear();
        for (index, (_, targets)) in self.planes.iter().enumerate() {
            let plane = index as u32;
            match targets {
                PlaneTargets::All => self
                    .members
                    .extend((0..particles.len() as u32).map(|p| (plane, p))),
                PlaneTargets::Particles(list) => {
                    self.members.extend(list.iter().map(|&p| (plane, p)))
                }
            }
        }
    }
    fn couple(&self, _join: &mut dyn FnMut(u32, u32)) {}
    fn project_all(&mut self, particles: &mut Particles) -> f64 {
        let mut largest = 0.0f64;
        for &member in &self.members {
            largest = largest.max(self.project_member(member, particles));
        }
        largest
    }
    fn project_one(&mut self, index: usize, particles: &mut Particles) -> f64 {
        self.project_member(self.members[index], particles)
    }
    fn violation(&self, index: usize, particles: &Particles) -> f64 {
        let (plane, i) = self.members[index];
        let s = depth(
            &self.planes[plane as usize].0,
            particles.position[i as usize],
            particles.radius[i as usize],
        );
        (-s).max(0.0)
    }
    fn is_local(&self) -> bool {
        true
    }
}
