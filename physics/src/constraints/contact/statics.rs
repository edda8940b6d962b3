//! Contacts between a sphere and a static collider (half-space, box, capsule,
//! sphere): the seed's "stay above this plane" along the shape's outward
//! normal at the sphere's centre, with positional friction and restitution.
//! Each moves one particle, so the Jacobi solver projects them in place.

use glam::DVec3;
use rayon::prelude::*;

use crate::constraints::ConstraintSet;
use crate::material::Material;
use crate::particles::Particles;
use crate::settings::ConstraintOrder;
use crate::shapes::Shape;

/// From this many contacts with one collider a sweep projects them in
/// ranges of [`CHUNK`] on the rayon pool (below it a dispatch costs more
/// than the range it would hand over).
const PARALLEL_FROM: usize = 768;
const CHUNK: usize = 384;

/// What a static contact's projection reads of the particles besides the
/// positions it moves.
struct Reads<'a> {
    previous: &'a [DVec3],
    inv_mass: &'a [f64],
    radius: &'a [f64],
}

impl<'a> Reads<'a> {
    /// The positions, to move, and what else a projection reads.
    fn split(particles: &'a mut Particles) -> (&'a mut [DVec3], Self) {
        let Particles {
            position,
            previous,
            inv_mass,
            radius,
            ..
        } = particles;
        let reads = Reads {
            previous,
            inv_mass,
            radius,
        };
        (position, reads)
    }
}

/// Projects contact `c` on `position`, the positions of the particles from
/// `base` on; returns the violation and the contact's new depth.
#[inline]
fn project(
    colliders: &[(Shape, Material)],
    c: &StaticContact,
    position: &mut [DVec3],
    base: usize,
    reads: &Reads<'_>,
) -> (f64, f64) {
    let i = c.particle as usize;
    if reads.inv_mass[i] == 0.0 {
        return (0.0, 0.0);
    }
    let shape = &colliders[c.collider as usize].0;
    let p = &mut position[i - base];
    let (distance, n) = shape.distance(*p);
    let error = distance - reads.radius[i];
    if error >= 0.0 {
        return (0.0, 0.0);
    }
    *p -= n * error;
    let depth = c.depth - error;
    let relative = *p - reads.previous[i];
    *p -= c.material.friction_correction(relative, n, depth, -error);
    (-error, depth)
}

/// A sphere–static-shape contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StaticContact {
    pub particle: u32,
    pub collider: u32,
    pub material: Material,
    pub approach: f64,
    pub depth: f64,
}

/// Static colliders and their contacts of one substep.
#[derive(Debug, Default)]
pub struct StaticContactSet {
    pub(crate) colliders: Vec<(Shape, Material)>,
    pub(crate) contacts: Vec<StaticContact>,
}

impl StaticContactSet {
    pub fn colliders(&self) -> &[(Shape, Material)] {
        &self.colliders
    }

    pub fn contacts(&self) -> &[StaticContact] {
        &self.contacts
    }

    fn project(&self, index: usize, particles: &mut Particles) -> (f64, f64) {
        let (position, reads) = Reads::split(particles);
        project(&self.colliders, &self.contacts[index], position, 0, &reads)
    }

    /// One sweep, each collider's contacts in ranges on the rayon pool when
    /// there are enough of them: a collider's contacts are one per particle,
    /// in particle order, so its ranges move disjoint runs of particles and
    /// the sweep's bits are those of one loop. Returns the largest violation.
    fn sweep_in_ranges(&mut self, particles: &mut Particles) -> f64 {
        let (position, reads) = Reads::split(particles);
        let colliders = &self.colliders;
        let mut largest = 0.0f64;
        let mut rest = &mut self.contacts[..];
        while let Some(first) = rest.first() {
            let collider = first.collider;
            let len = rest.partition_point(|c| c.collider == collider);
            let (block, after) = rest.split_at_mut(len);
            rest = after;
            if len < PARALLEL_FROM {
                for c in block.iter_mut() {
                    let (violation, depth) = project(colliders, c, position, 0, &reads);
                    c.depth = depth.max(c.depth);
                    largest = largest.max(violation);
                }
                continue;
            }
            // Each range's particles: from its first contact's particle to
            // the next range's first (the last range's to the end).
            let starts: Vec<usize> = (block.chunks(CHUNK))
                .map(|c| c[0].particle as usize)
                .collect();
            let mut parts = Vec::with_capacity(starts.len());
            let mut at = starts[0];
            let mut tail = &mut position[at..];
            for (j, contacts) in block.chunks_mut(CHUNK).enumerate() {
                let end = starts.get(j + 1).copied().unwrap_or(at + tail.len());
                let (part, rest) = std::mem::take(&mut tail).split_at_mut(end - at);
                parts.push((contacts, part, at));
                (tail, at) = (rest, end);
            }
            let found = parts
                .into_par_iter()
                .map(|(contacts, part, from)| {
                    let mut largest = 0.0f64;
                    for c in contacts.iter_mut() {
                        let (violation, depth) = project(colliders, c, part, from, &reads);
                        c.depth = depth.max(c.depth);
                        largest = largest.max(violation);
                    }
                    largest
                })
                .reduce(|| 0.0, f64::max);
            largest = largest.max(found);
        }
        largest
    }

    pub(crate) fn restitution(&self, particles: &mut Particles, h: f64, threshold: f64) {
        for c in &self.contacts {
            let i = c.particle as usize;
            if c.material.restitution <= 0.0
                || c.approach > -threshold
                || c.depth <= 0.0
                || particles.inv_mass[i] == 0.0
            {
                continue;
            }
            let (_, n) = self.colliders[c.collider as usize]
                .0
                .distance(particles.position[i]);
            let now = (particles.position[i] - particles.previous[i]).dot(n) / h;
            let wanted = -c.material.restitution * c.approach;
            particles.previous[i] -= n * ((wanted - now) * h);
        }
    }
}

impl ConstraintSet for StaticContactSet {
    fn name(&self) -> &'static str {
        "static_contact"
    }
    fn len(&self) -> usize {
        self.contacts.len()
    }
    fn prepare(&mut self, _particles: &Particles, _order: ConstraintOrder) {}
    fn couple(&self, _join: &mut dyn FnMut(u32, u32)) {}
    fn project_all(&mut self, particles: &mut Particles) -> f64 {
        self.sweep_in_ranges(particles)
    }
    fn project_one(&mut self, index: usize, particles: &mut Particles) -> f64 {
        let (violation, depth) = self.project(index, particles);
        self.contacts[index].depth = depth.max(self.contacts[index].depth);
        violation
    }
    fn violation(&self, index: usize, particles: &Particles) -> f64 {
        let c = &self.contacts[index];
        let i = c.particle as usize;
        let (distance, _) = self.colliders[c.collider as usize]
            .0
            .distance(particles.position[i]);
        (particles.radius[i] - distance).max(0.0)
    }
    fn is_local(&self) -> bool {
        true
    }
}
