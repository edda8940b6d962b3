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

    /// `iterations` Gauss-Seidel sweeps (at least one) when these contacts
    /// are all a solve has; returns the last one's largest violation (what
    /// `Largest` keeps of it).
    ///
    /// A sweep in which no projection wrote leaves every position as it
    /// found it, and each depth at `max(0, depth)`, which a second sweep
    /// leaves as it is: every sweep after it would find and do the same.
    /// So the sweeps stop there, with the bits all of them would have left
    /// and the same last violation (none). A particle resting on the ground
    /// reaches that within a few of a substep's iterations.
    pub(crate) fn cascade(&mut self, particles: &mut Particles, iterations: u32) -> f64 {
        let mut largest = 0.0;
        for _ in 0..iterations {
            let (swept, moved) = self.sweep_in_ranges(particles);
            largest = if swept > 0.0 { swept } else { 0.0 };
            if !moved {
                break;
            }
        }
        largest
    }

    /// One sweep, each collider's contacts in ranges on the rayon pool when
    /// there are enough of them: a collider's contacts are one per particle,
    /// in particle order, so its ranges move disjoint runs of particles and
    /// the sweep's bits are those of one loop. Returns the largest violation
    /// and whether any projection wrote (its violation is then not 0: a
    /// positive depth, or NaN).
    fn sweep_in_ranges(&mut self, particles: &mut Particles) -> (f64, bool) {
        let (position, reads) = Reads::split(particles);
        let colliders = &self.colliders;
        let mut largest = 0.0f64;
        let mut moved = false;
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
                    moved |= violation != 0.0;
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
                    let mut moved = false;
                    for c in contacts.iter_mut() {
                        let (violation, depth) = project(colliders, c, part, from, &reads);
                        c.depth = depth.max(c.depth);
                        largest = largest.max(violation);
                        moved |= violation != 0.0;
                    }
                    (largest, moved)
                })
                .reduce(|| (0.0, false), |a, b| (a.0.max(b.0), a.1 | b.1));
            largest = largest.max(found.0);
            moved |= found.1;
        }
        (largest, moved)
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
        self.sweep_in_ranges(particles).0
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

#[cfg(test)]
mod tests {
    use glam::{DQuat, DVec3};

    use crate::constraints::ConstraintSet;
    use crate::material::Material;
    use crate::shapes::Shape;
    use crate::{ParticleDesc, World, WorldSettings};

    /// The cascade that stops at a sweep which wrote nothing leaves the
    /// positions, the depths and the last violation bit for bit as every
    /// sweep run would: checked substep after substep for particles
    /// resting, sliding, and falling onto a slope and a tilted box.
    #[test]
    fn a_cascade_that_stops_early_leaves_the_bits_of_every_sweep() {
        let mut world = World::new(WorldSettings::default(), 1.0 / 60.0).expect("world");
        let slope = DVec3::new(0.1, 1.0, 0.05).normalize();
        let shapes = [
            Shape::HalfSpace {
                point: DVec3::ZERO,
                normal: slope,
            },
            Shape::Box {
                center: DVec3::new(2.0, 0.3, 0.0),
                rotation: DQuat::from_rotation_y(0.4) * DQuat::from_rotation_x(0.2),
                half_extents: DVec3::new(0.5, 0.3, 0.5),
            },
        ];
        for shape in shapes {
            world
                .add_collider(shape, Material::default())
                .expect("collider");
        }
        for k in 0..12 {
            let at = DVec3::new(0.35 * k as f64, 0.1 + 0.2 * (k % 4) as f64, 0.0);
            world
                .add_particle(ParticleDesc::new(at, 1.0).with_radius(0.1))
                .expect("particle");
        }
        let mut stopped_early = 0;
        for _ in 0..240 {
            world.step();
            let statics = world.constraints.static_contact.as_mut().expect("statics");
            if statics.contacts.is_empty() {
                continue;
            }
            let (positions, contacts) =
                (world.particles.position.clone(), statics.contacts.clone());
            let last = statics.cascade(&mut world.particles, 8);
            let cascaded = (world.particles.position.clone(), statics.contacts.clone());
            world.particles.position = positions;
            statics.contacts = contacts;
            let mut every = 0.0;
            let mut sweeps_writing = 0;
            for _ in 0..8 {
                let before = world.particles.position.clone();
                every = statics.project_all(&mut world.particles);
                sweeps_writing += usize::from(before != world.particles.position);
            }
            stopped_early += usize::from(sweeps_writing < 7);
            let bits = |v: &[DVec3]| {
                v.iter()
                    .map(|p| p.to_array().map(f64::to_bits))
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(&cascaded.0), bits(&world.particles.position));
            let depths = |c: &[super::StaticContact]| {
                c.iter().map(|c| c.depth.to_bits()).collect::<Vec<_>>()
            };
            assert_eq!(depths(&cascaded.1), depths(&statics.contacts));
            assert_eq!(last.to_bits(), every.max(0.0).to_bits());
        }
        // The stop is what is tested: it must have come before the end.
        assert!(stopped_early > 0);
    }
}
