//! Contacts between a sphere and a static collider (half-space, box, capsule,
//! sphere): the seed's "stay above this plane" along the shape's outward
//! normal at the sphere's centre, with positional friction and restitution.
//! Each moves one particle, so the Jacobi solver projects them in place.

use crate::constraints::ConstraintSet;
use crate::material::Material;
use crate::particles::Particles;
use crate::settings::ConstraintOrder;
use crate::shapes::Shape;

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
    fn couple(&self, _join: &mut dyn FnMut(u32, u32)) {}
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
