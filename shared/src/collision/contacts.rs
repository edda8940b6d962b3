//! Contacts, regenerated every substep by the collision stage and solved with
//! the other constraints: sphere–sphere ("at least `r_a + r_b` apart", the
//! seed's inequality) and sphere–static shape (the half-space rule along the
//! shape's local normal), each with positional friction (see [`super::material`]).
//!
//! Friction needs the normal correction accumulated over the substep's
//! iterations (`depth`): static friction holds while the tangential motion of
//! the substep is below `μs · depth` and then cancels all of it (idempotent from
//! one iteration to the next); kinetic friction removes `μk` times each
//! iteration's own normal correction, so over the substep it removes `μk · depth`.

use glam::DVec3;

use super::material::Material;
use super::shapes::Shape;
use crate::constraints::ConstraintSet;
use crate::constraints::coloring::{self, Batches};
use crate::math::normalize_or;
use crate::particles::Particles;
use crate::settings::ConstraintOrder;

/// A sphere–sphere contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    pub a: u32,
    pub b: u32,
    /// `r_a + r_b`: the distance the centres must keep.
    pub reach: f64,
    pub material: Material,
    /// Normal speed of approach when the contact was made (m/s, negative = closing).
    pub approach: f64,
    /// Normal correction accumulated this substep (m).
    pub depth: f64,
    /// Factors on the two inverse masses for this contact (stack mass scaling:
    /// the higher particle counts as lighter); `[1, 1]` when off.
    pub weight_scale: [f64; 2],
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

/// The sphere–sphere contacts of one substep.
#[derive(Debug, Default)]
pub struct ContactSet {
    pub(crate) contacts: Vec<Contact>,
    batches: Batches,
}

impl ContactSet {
    pub fn contacts(&self) -> &[Contact] {
        &self.contacts
    }

    fn project(c: &mut Contact, particles: &mut Particles) -> f64 {
        let (a, b) = (c.a as usize, c.b as usize);
        let (wa, wb) = (
            particles.inv_mass[a] * c.weight_scale[0],
            particles.inv_mass[b] * c.weight_scale[1],
        );
        let w = wa + wb;
        let delta = particles.position[a] - particles.position[b];
        let length = delta.length();
        let error = length - c.reach;
        if error >= 0.0 || w == 0.0 {
            return 0.0;
        }
        let n = normalize_or(delta, DVec3::X);
        let push = n * (-error / w);
        particles.position[a] += push * wa;
        particles.position[b] -= push * wb;
        c.depth -= error;
        let relative = (particles.position[a] - particles.previous[a])
            - (particles.position[b] - particles.previous[b]);
        let cancel = c.material.friction_correction(relative, n, c.depth, -error) / w;
        particles.position[a] -= cancel * wa;
        particles.position[b] += cancel * wb;
        -error
    }

    /// After the solve: impacts with restitution bounce back at `e` times their
    /// approach speed (the velocity pass of PBD, done on previous positions).
    pub(crate) fn restitution(&self, particles: &mut Particles, h: f64, threshold: f64) {
        for c in &self.contacts {
            if c.material.restitution <= 0.0 || c.approach > -threshold || c.depth <= 0.0 {
                continue;
            }
            let (a, b) = (c.a as usize, c.b as usize);
            let (wa, wb) = (particles.inv_mass[a], particles.inv_mass[b]);
            let w = wa + wb;
            if w == 0.0 {
                continue;
            }
            let n = normalize_or(particles.position[a] - particles.position[b], DVec3::X);
            let va = particles.position[a] - particles.previous[a];
            let vb = particles.position[b] - particles.previous[b];
            let now = (va - vb).dot(n) / h;
            let wanted = -c.material.restitution * c.approach;
            let change = n * ((wanted - now) * h / w);
            particles.previous[a] -= change * wa;
            particles.previous[b] += change * wb;
        }
    }

    pub(crate) fn set(&mut self, contacts: Vec<Contact>) {
        self.contacts = contacts;
    }

    /// The contact buffer, emptied, for the next substep to refill.
    pub(crate) fn take(&mut self) -> Vec<Contact> {
        let mut contacts = std::mem::take(&mut self.contacts);
        contacts.clear();
        contacts
    }
}

impl ConstraintSet for ContactSet {
    fn name(&self) -> &'static str {
        "contact"
    }
    fn len(&self) -> usize {
        self.contacts.len()
    }
    fn prepare(&mut self, particles: &Particles, order: ConstraintOrder) {
        self.batches = match order {
            ConstraintOrder::Batched => coloring::color(
                self.contacts.len(),
                particles.len(),
                |p| particles.inv_mass[p as usize] > 0.0,
                |i, f| {
                    f(self.contacts[i].a);
                    f(self.contacts[i].b);
                },
            ),
            _ => Batches::sequential(self.contacts.len()),
        };
    }
    fn project_all(&mut self, particles: &mut Particles) -> f64 {
        let mut largest = 0.0f64;
        for k in 0..self.batches.order.len() {
            let i = self.batches.order[k] as usize;
            largest = largest.max(Self::project(&mut self.contacts[i], particles));
        }
        largest
    }
    fn project_one(&mut self, index: usize, particles: &mut Particles) -> f64 {
        let i = self.batches.order[index] as usize;
        Self::project(&mut self.contacts[i], particles)
    }
    fn violation(&self, index: usize, particles: &Particles) -> f64 {
        let c = &self.contacts[self.batches.order[index] as usize];
        let length = (particles.position[c.a as usize] - particles.position[c.b as usize]).length();
        (c.reach - length).max(0.0)
    }
    fn jacobi_slots(&self, out: &mut Vec<u32>) {
        for &i in &self.batches.order {
            let c = &self.contacts[i as usize];
            out.extend([c.a, c.b]);
        }
    }
    fn jacobi_corrections(&self, particles: &Particles, out: &mut [DVec3]) -> f64 {
        let mut largest = 0.0f64;
        for (&i, slot) in self.batches.order.iter().zip(out.chunks_exact_mut(2)) {
            let c = &self.contacts[i as usize];
            let (a, b) = (c.a as usize, c.b as usize);
            let (wa, wb) = (particles.inv_mass[a], particles.inv_mass[b]);
            let delta = particles.position[a] - particles.position[b];
            let error = delta.length() - c.reach;
            if error >= 0.0 || wa + wb == 0.0 {
                slot[0] = DVec3::ZERO;
                slot[1] = DVec3::ZERO;
                continue;
            }
            let push = normalize_or(delta, DVec3::X) * (-error / (wa + wb));
            slot[0] = push * wa;
            slot[1] = -push * wb;
            largest = largest.max(-error);
        }
        largest
    }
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
        let c = &self.contacts[index];
        let i = c.particle as usize;
        if particles.inv_mass[i] == 0.0 {
            return (0.0, 0.0);
        }
        let shape = &self.colliders[c.collider as usize].0;
        let (distance, n) = shape.distance(particles.position[i]);
        let error = distance - particles.radius[i];
        if error >= 0.0 {
            return (0.0, 0.0);
        }
        particles.position[i] -= n * error;
        let depth = c.depth - error;
        let relative = particles.position[i] - particles.previous[i];
        particles.position[i] -= c.material.friction_correction(relative, n, depth, -error);
        (-error, depth)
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
    fn project_all(&mut self, particles: &mut Particles) -> f64 {
        let mut largest = 0.0f64;
        for k in 0..self.contacts.len() {
            let (violation, depth) = self.project(k, particles);
            self.contacts[k].depth = depth.max(self.contacts[k].depth);
            largest = largest.max(violation);
        }
        largest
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
