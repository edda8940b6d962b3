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
    /// `a` and `b` as indices into the set's [`Local`] copy (cell order).
    pub(crate) local: [u32; 2],
}

/// The colliding particles copied in broad-phase cell order: the sweep over the
/// contacts (which come in cell order) then reads and writes a compact, mostly
/// forward-moving range of memory instead of jumping across the particle arrays
/// by id, which past the L2 cache costs a memory round trip per contact. The
/// copy is exact, so results are bit-identical to solving on the particles.
#[derive(Clone, Debug, Default)]
pub(crate) struct Local {
    /// `members[k]`: the particle copied into slot `k`.
    pub(crate) members: Vec<u32>,
    pub(crate) position: Vec<DVec3>,
    pub(crate) previous: Vec<DVec3>,
    pub(crate) inv_mass: Vec<f64>,
    pub(crate) radius: Vec<f64>,
}

impl Local {
    /// Copies `members` (slot order) with their positions already gathered.
    pub(crate) fn fill(&mut self, particles: &Particles, members: &[u32], positions: &[DVec3]) {
        self.members.clear();
        self.members.extend_from_slice(members);
        self.position.clear();
        self.position.extend_from_slice(positions);
        let gather = |out: &mut Vec<f64>, from: &[f64]| {
            out.clear();
            out.extend(members.iter().map(|&m| from[m as usize]));
        };
        gather(&mut self.inv_mass, &particles.inv_mass);
        gather(&mut self.radius, &particles.radius);
        self.previous.clear();
        self.previous
            .extend(members.iter().map(|&m| particles.previous[m as usize]));
    }

    fn load_positions(&mut self, particles: &Particles) {
        for (p, &m) in self.position.iter_mut().zip(&self.members) {
            *p = particles.position[m as usize];
        }
    }

    fn store_positions(&self, particles: &mut Particles) {
        for (p, &m) in self.position.iter().zip(&self.members) {
            particles.position[m as usize] = *p;
        }
    }
}

/// The arrays one contact projection reads and writes.
struct Bodies<'a> {
    position: &'a mut [DVec3],
    previous: &'a [DVec3],
    inv_mass: &'a [f64],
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
#[derive(Clone, Debug, Default)]
pub struct ContactSet {
    /// Stored in solve order once prepared (so a sweep reads them front to
    /// back, not hopping within a chunk by colour); `slot_of[i]` is where the
    /// `i`-th contact made (insertion order) is stored.
    pub(crate) contacts: Vec<Contact>,
    slot_of: Vec<u32>,
    /// Whether any contact has restitution (else the bounce pass is skipped).
    bouncy: bool,
    pub(crate) local: Local,
    batches: Batches,
    /// The previous storage, reused for the next reordering.
    spare: Vec<Contact>,
}

impl ContactSet {
    pub fn contacts(&self) -> &[Contact] {
        &self.contacts
    }

    /// Projects `c`, whose particles are `a` and `b` in `bodies`.
    fn project(c: &mut Contact, [a, b]: [usize; 2], bodies: &mut Bodies<'_>) -> f64 {
        let (wa, wb) = (
            bodies.inv_mass[a] * c.weight_scale[0],
            bodies.inv_mass[b] * c.weight_scale[1],
        );
        let w = wa + wb;
        let position = &mut *bodies.position;
        let delta = position[a] - position[b];
        let length = delta.length();
        let error = length - c.reach;
        if error >= 0.0 || w == 0.0 {
            return 0.0;
        }
        let n = normalize_or(delta, DVec3::X);
        let push = n * (-error / w);
        position[a] += push * wa;
        position[b] -= push * wb;
        c.depth -= error;
        let relative = (position[a] - bodies.previous[a]) - (position[b] - bodies.previous[b]);
        let cancel = c.material.friction_correction(relative, n, c.depth, -error) / w;
        position[a] -= cancel * wa;
        position[b] += cancel * wb;
        -error
    }

    /// Projects `c` on the particles themselves (by id).
    fn project_on(c: &mut Contact, particles: &mut Particles) -> f64 {
        let ends = [c.a as usize, c.b as usize];
        let mut bodies = Bodies {
            position: &mut particles.position,
            previous: &particles.previous,
            inv_mass: &particles.inv_mass,
        };
        Self::project(c, ends, &mut bodies)
    }

    /// After the solve: impacts with restitution bounce back at `e` times their
    /// approach speed (the velocity pass of PBD, done on previous positions).
    pub(crate) fn restitution(&self, particles: &mut Particles, h: f64, threshold: f64) {
        if !self.bouncy {
            return;
        }
        // In insertion order: bounces share particles, so the order is part of the result.
        for &slot in &self.slot_of {
            let c = &self.contacts[slot as usize];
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

    /// This substep's contacts, in the order they were made (insertion order).
    pub(crate) fn set(&mut self, contacts: Vec<Contact>) {
        self.bouncy = contacts.iter().any(|c| c.material.restitution > 0.0);
        self.contacts = contacts;
        self.slot_of.clear();
        self.slot_of.extend(0..self.contacts.len() as u32);
    }

    /// Stores the contacts in the solve order `order` (insertion indices, the
    /// k-th to solve first), so that `batches.order` becomes the identity.
    fn store_in_order(&mut self, order: &[u32]) {
        self.spare.clear();
        self.spare.extend(
            order
                .iter()
                .map(|&i| self.contacts[self.slot_of[i as usize] as usize]),
        );
        std::mem::swap(&mut self.contacts, &mut self.spare);
        for (k, &i) in order.iter().enumerate() {
            self.slot_of[i as usize] = k as u32;
        }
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
        // Masses may have changed since the copy was made.
        let local = &mut self.local;
        for (w, &m) in local.inv_mass.iter_mut().zip(&local.members) {
            *w = particles.inv_mass[m as usize];
        }
        // Coloured in insertion order on the copy's slots: the same conflicts as
        // on particle ids (one slot per particle), so the same batches.
        let (contacts, slot_of) = (&self.contacts, &self.slot_of);
        let mut batches = match order {
            ConstraintOrder::Batched => coloring::color(
                contacts.len(),
                local.members.len(),
                |p| local.inv_mass[p as usize] > 0.0,
                |i, f| {
                    let c = &contacts[slot_of[i] as usize];
                    f(c.local[0]);
                    f(c.local[1]);
                },
            ),
            _ => Batches::sequential(contacts.len()),
        };
        self.store_in_order(&batches.order);
        for (k, slot) in batches.order.iter_mut().enumerate() {
            *slot = k as u32;
        }
        self.batches = batches;
    }
    fn project_all(&mut self, particles: &mut Particles) -> f64 {
        let local = &mut self.local;
        local.load_positions(particles);
        let mut bodies = Bodies {
            position: &mut local.position,
            previous: &local.previous,
            inv_mass: &local.inv_mass,
        };
        let mut largest = 0.0f64;
        for k in 0..self.batches.order.len() {
            let c = &mut self.contacts[self.batches.order[k] as usize];
            let ends = [c.local[0] as usize, c.local[1] as usize];
            largest = largest.max(Self::project(c, ends, &mut bodies));
        }
        local.store_positions(particles);
        largest
    }
    fn project_one(&mut self, index: usize, particles: &mut Particles) -> f64 {
        let i = self.batches.order[index] as usize;
        Self::project_on(&mut self.contacts[i], particles)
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

#[cfg(test)]
mod tests {
    use crate::collision::Material;
    use crate::constraints::ConstraintSet;
    use crate::settings::ConstraintOrder;
    use crate::{World, WorldSettings, builders};

    /// The sweep over the cell-ordered copy moves every particle exactly as
    /// projecting the same contacts one by one on the particles themselves, and
    /// preparing again (re-colouring from insertion order) changes nothing.
    #[test]
    fn the_cell_ordered_sweep_matches_projecting_on_the_particles() {
        let mut world = World::new(WorldSettings::default(), 1.0 / 60.0).expect("world");
        builders::open_box(&mut world, 0.5, 2.0, Material::default()).expect("box");
        builders::pile(&mut world, 400, 0.05, 0.1, 0.5, 3).expect("pile");
        for _ in 0..40 {
            world.step();
        }
        let mut swept = world.constraints.contact.take().expect("contacts");
        assert!(swept.len() > 500, "{} contacts", swept.len());
        let prepared_once = swept.clone();
        swept.prepare(&world.particles, ConstraintOrder::Batched);
        assert_eq!(swept.contacts(), prepared_once.contacts());
        assert_eq!(swept.batches, prepared_once.batches);

        let mut one_by_one = swept.clone();
        let mut by_copy = world.particles.clone();
        let mut by_id = world.particles.clone();
        let moved = swept.project_all(&mut by_copy);
        assert!(moved > 0.0, "the pile's contacts must push");
        let mut largest = 0.0f64;
        for k in 0..one_by_one.len() {
            largest = largest.max(one_by_one.project_one(k, &mut by_id));
        }
        assert_eq!(moved, largest);
        assert_eq!(by_copy, by_id);
        assert_eq!(swept.contacts(), one_by_one.contacts());
    }
}
