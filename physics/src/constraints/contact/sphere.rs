//! Sphere–sphere contacts ("at least `r_a + r_b` apart", the seed's
//! inequality, the rule of [`AtLeast`]) with positional friction
//! ([`crate::material`]) and restitution.
//!
//! Sphere–sphere contacts are coloured chunk by chunk as the narrow phase makes
//! them (`ContactBuilder`) and stored in solve order, what the sweep reads
//! (48 bytes each) apart from what it writes (the depth) and from what only
//! the bounce pass reads: a sweep streams through them front to back.

use glam::DVec3;

use super::local::Local;
use crate::constraints::coloring::{self, CHUNK};
use crate::constraints::{AtLeast, ConstraintSet, JacobiSlots, PairRule};
use crate::material::{Friction, Material};
use crate::math::normalize_or;
use crate::particles::Particles;
use crate::settings::ConstraintOrder;

/// A sphere–sphere contact, as [`ContactSet::contacts`] shows it.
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

/// What a sweep reads of one sphere–sphere contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Pair {
    /// The two particles as slots of the set's [`Local`] copy (cell order).
    pub(crate) ends: [u32; 2],
    pub(crate) reach: f64,
    pub(crate) weight_scale: [f64; 2],
    pub(crate) friction: Friction,
}

// The size the documentation gives (ARCHITECTURE.md, docs/PERFORMANCE.md).
const _: () = assert!(std::mem::size_of::<Pair>() == 48);

/// A contact as the narrow phase makes it, before it is coloured and stored.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct NewContact {
    pub(crate) pair: Pair,
    pub(crate) approach: f64,
    pub(crate) restitution: f64,
}

/// The arrays one contact projection reads and writes.
struct Bodies<'a> {
    position: &'a mut [DVec3],
    previous: &'a [DVec3],
    inv_mass: &'a [f64],
}

/// The sphere–sphere contacts of one substep, stored in solve order (a sweep
/// reads them front to back); `slot_of[i]` is where the `i`-th contact made
/// (insertion order) is stored.
#[derive(Clone, Debug, Default)]
pub struct ContactSet {
    /// What the sweep reads.
    pairs: Vec<Pair>,
    /// Normal correction accumulated this substep, per stored contact (m).
    depth: Vec<f64>,
    /// Read by the bounce pass only.
    approach: Vec<f64>,
    restitution: Vec<f64>,
    slot_of: Vec<u32>,
    /// Whether any contact has restitution (else the bounce pass is skipped).
    bouncy: bool,
    pub(crate) local: Local,
    /// The contacts made, in insertion order, before they are stored.
    made: Vec<NewContact>,
}

/// A read-only view of a [`ContactSet`]'s contacts, in solve order.
#[derive(Clone, Copy, Debug)]
pub struct Contacts<'a> {
    set: &'a ContactSet,
}

impl<'a> Contacts<'a> {
    pub fn len(&self) -> usize {
        self.set.pairs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.set.pairs.is_empty()
    }

    pub fn iter(&self) -> impl Iterator<Item = Contact> + 'a {
        let set = self.set;
        (0..set.pairs.len()).map(move |k| set.contact(k))
    }
}

/// Fills a [`ContactSet`] during the narrow phase: contacts are coloured and
/// stored a chunk ([`CHUNK`]) at a time while the chunk is still in cache,
/// exactly as colouring them all afterwards in chunks of [`CHUNK`] would.
pub(crate) struct ContactBuilder<'a> {
    set: &'a mut ContactSet,
    batched: bool,
}

impl ContactBuilder<'_> {
    pub(crate) fn local(&self) -> &Local {
        &self.set.local
    }

    pub(crate) fn push(&mut self, contact: NewContact) {
        self.set.made.push(contact);
        if self.set.made.len() == CHUNK {
            self.store_chunk();
        }
    }

    /// Colours the contacts made since the last chunk and stores them in solve order.
    fn store_chunk(&mut self) {
        let set = &mut *self.set;
        let order = if self.batched {
            // The chunk's slots lie in a window of the copy: colour on that.
            let (mut lo, mut hi) = (u32::MAX, 0);
            for c in &set.made {
                lo = lo.min(c.pair.ends[0]).min(c.pair.ends[1]);
                hi = hi.max(c.pair.ends[0]).max(c.pair.ends[1]);
            }
            let window = (hi + 1).saturating_sub(lo) as usize;
            let (made, inv_mass) = (&set.made, &set.local.inv_mass);
            let batches = coloring::color(
                made.len(),
                window,
                |p| inv_mass[(p + lo) as usize] > 0.0,
                |i, f| {
                    let [a, b] = made[i].pair.ends;
                    f(a - lo);
                    f(b - lo);
                },
            );
            batches.order
        } else {
            (0..set.made.len() as u32).collect()
        };
        let made = &set.made;
        let base = set.pairs.len() as u32;
        let inserted = set.slot_of.len();
        set.slot_of.resize(inserted + made.len(), 0);
        for (k, &i) in order.iter().enumerate() {
            set.slot_of[inserted + i as usize] = base + k as u32;
        }
        let made_in = |k: &u32| &made[*k as usize];
        set.pairs.extend(order.iter().map(|k| made_in(k).pair));
        set.approach
            .extend(order.iter().map(|k| made_in(k).approach));
        set.restitution
            .extend(order.iter().map(|k| made_in(k).restitution));
        set.bouncy |= made.iter().any(|c| c.restitution > 0.0);
        set.made.clear();
    }

    /// Stores the last chunk: the set is ready to solve.
    pub(crate) fn finish(mut self) {
        if !self.set.made.is_empty() {
            self.store_chunk();
        }
        self.set.depth.clear();
        self.set.depth.resize(self.set.pairs.len(), 0.0);
    }
}

impl ContactSet {
    /// A view of the contacts, in solve order.
    pub fn contacts(&self) -> Contacts<'_> {
        Contacts { set: self }
    }

    /// The stored contact `k`.
    fn contact(&self, k: usize) -> Contact {
        let (pair, [a, b]) = (&self.pairs[k], self.ends(k));
        let friction = pair.friction;
        Contact {
            a,
            b,
            reach: pair.reach,
            material: Material {
                static_friction: friction.static_friction,
                kinetic_friction: friction.kinetic_friction,
                restitution: self.restitution[k],
            },
            approach: self.approach[k],
            depth: self.depth[k],
            weight_scale: pair.weight_scale,
        }
    }

    /// The particle ids of stored contact `k`.
    fn ends(&self, k: usize) -> [u32; 2] {
        self.pairs[k].ends.map(|e| self.local.members[e as usize])
    }

    /// Empties the set for this substep's contacts, made on the copy in `local`
    /// (filled already) and coloured as they come when `order` is batched.
    pub(crate) fn build(&mut self, order: ConstraintOrder) -> ContactBuilder<'_> {
        self.pairs.clear();
        self.approach.clear();
        self.restitution.clear();
        self.slot_of.clear();
        self.made.clear();
        self.bouncy = false;
        ContactBuilder {
            set: self,
            batched: order == ConstraintOrder::Batched,
        }
    }

    /// Projects a contact whose particles are `a` and `b` in `bodies`: the
    /// `min_distance` rule ([`AtLeast`]) with the pair's weights and friction.
    /// The push is along the unit normal, which friction needs anyway.
    fn project(pair: &Pair, depth: &mut f64, [a, b]: [usize; 2], bodies: &mut Bodies<'_>) -> f64 {
        let (wa, wb) = (
            bodies.inv_mass[a] * pair.weight_scale[0],
            bodies.inv_mass[b] * pair.weight_scale[1],
        );
        let w = wa + wb;
        let position = &mut *bodies.position;
        let delta = position[a] - position[b];
        let length = delta.length();
        let error = length - pair.reach;
        if !AtLeast::active(error) || w == 0.0 {
            return 0.0;
        }
        let n = normalize_or(delta, DVec3::X);
        let push = n * (-error / w);
        position[a] += push * wa;
        position[b] -= push * wb;
        *depth -= error;
        let relative = (position[a] - bodies.previous[a]) - (position[b] - bodies.previous[b]);
        let cancel = pair.friction.correction(relative, n, *depth, -error) / w;
        position[a] -= cancel * wa;
        position[b] += cancel * wb;
        AtLeast::violation(error)
    }

    /// After the solve: impacts with restitution bounce back at `e` times their
    /// approach speed (the velocity pass of PBD, done on previous positions).
    pub(crate) fn restitution(&self, particles: &mut Particles, h: f64, threshold: f64) {
        if !self.bouncy {
            return;
        }
        // In insertion order: bounces share particles, so the order is part of the result.
        for &slot in &self.slot_of {
            let k = slot as usize;
            let (restitution, approach) = (self.restitution[k], self.approach[k]);
            if restitution <= 0.0 || approach > -threshold || self.depth[k] <= 0.0 {
                continue;
            }
            let [a, b] = self.ends(k).map(|e| e as usize);
            let (wa, wb) = (particles.inv_mass[a], particles.inv_mass[b]);
            let w = wa + wb;
            if w == 0.0 {
                continue;
            }
            let n = normalize_or(particles.position[a] - particles.position[b], DVec3::X);
            let va = particles.position[a] - particles.previous[a];
            let vb = particles.position[b] - particles.previous[b];
            let now = (va - vb).dot(n) / h;
            let wanted = -restitution * approach;
            let change = n * ((wanted - now) * h / w);
            particles.previous[a] -= change * wa;
            particles.previous[b] += change * wb;
        }
    }
}

impl ConstraintSet for ContactSet {
    fn name(&self) -> &'static str {
        "contact"
    }
    fn len(&self) -> usize {
        self.pairs.len()
    }
    fn prepare(&mut self, particles: &Particles, order: ConstraintOrder) {
        // Masses may have changed since the copy was made: colour again, from
        // insertion order, exactly as the narrow phase did.
        self.local.reload_masses(particles);
        let made: Vec<NewContact> = self
            .slot_of
            .iter()
            .map(|&k| {
                let k = k as usize;
                NewContact {
                    pair: self.pairs[k],
                    approach: self.approach[k],
                    restitution: self.restitution[k],
                }
            })
            .collect();
        let depth: Vec<f64> = self
            .slot_of
            .iter()
            .map(|&k| self.depth[k as usize])
            .collect();
        let mut builder = self.build(order);
        for c in made {
            builder.push(c);
        }
        builder.finish();
        for (i, d) in depth.into_iter().enumerate() {
            self.depth[self.slot_of[i] as usize] = d;
        }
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
        for (pair, depth) in self.pairs.iter().zip(&mut self.depth) {
            let ends = pair.ends.map(|e| e as usize);
            largest = largest.max(Self::project(pair, depth, ends, &mut bodies));
        }
        local.store_positions(particles);
        largest
    }
    fn project_one(&mut self, index: usize, particles: &mut Particles) -> f64 {
        let ends = self.ends(index).map(|e| e as usize);
        let mut bodies = Bodies {
            position: &mut particles.position,
            previous: &particles.previous,
            inv_mass: &particles.inv_mass,
        };
        Self::project(
            &self.pairs[index],
            &mut self.depth[index],
            ends,
            &mut bodies,
        )
    }
    fn violation(&self, index: usize, particles: &Particles) -> f64 {
        let [a, b] = self.ends(index);
        let length = (particles.position[a as usize] - particles.position[b as usize]).length();
        (self.pairs[index].reach - length).max(0.0)
    }
    fn jacobi_slots(&self, out: &mut JacobiSlots) {
        for k in 0..self.pairs.len() {
            out.push(self.ends(k));
        }
    }
    fn jacobi_corrections(&self, particles: &Particles, out: &mut [DVec3]) -> f64 {
        let mut largest = 0.0f64;
        for (k, slot) in out.chunks_exact_mut(2).enumerate().take(self.pairs.len()) {
            let [a, b] = self.ends(k).map(|e| e as usize);
            let (wa, wb) = (particles.inv_mass[a], particles.inv_mass[b]);
            let delta = particles.position[a] - particles.position[b];
            let error = delta.length() - self.pairs[k].reach;
            if !AtLeast::active(error) || wa + wb == 0.0 {
                slot[0] = DVec3::ZERO;
                slot[1] = DVec3::ZERO;
                continue;
            }
            let push = normalize_or(delta, DVec3::X) * (-error / (wa + wb));
            slot[0] = push * wa;
            slot[1] = -push * wb;
            largest = largest.max(AtLeast::violation(error));
        }
        largest
    }
}

#[cfg(test)]
mod tests {
    use crate::constraints::ConstraintSet;
    use crate::constraints::coloring::{self, CHUNK};
    use crate::material::Material;
    use crate::settings::ConstraintOrder;
    use crate::{World, WorldSettings, builders};

    /// The contacts, coloured chunk by chunk as the narrow phase makes them, are
    /// stored in the order colouring them all afterwards gives; the sweep over
    /// the cell-ordered copy moves every particle exactly as projecting the same
    /// contacts one by one on the particles themselves; and preparing again
    /// (re-colouring from insertion order) changes nothing.
    #[test]
    fn the_cell_ordered_sweep_matches_projecting_on_the_particles() {
        let mut world = World::new(WorldSettings::default(), 1.0 / 60.0).expect("world");
        builders::open_box(&mut world, 0.6, 2.0, Material::default()).expect("box");
        builders::pile(&mut world, 2000, 0.05, 0.1, 0.6, 3).expect("pile");
        for _ in 0..40 {
            world.step();
        }
        let mut swept = world.constraints.contact.take().expect("contacts");
        assert!(swept.len() > CHUNK, "{} contacts", swept.len());
        let made_by_the_narrow_phase: Vec<_> = swept.contacts().iter().collect();
        swept.prepare(&world.particles, ConstraintOrder::Batched);
        let prepared_again: Vec<_> = swept.contacts().iter().collect();
        assert_eq!(prepared_again, made_by_the_narrow_phase);
        // Colouring them all afterwards (in chunks, from insertion order) gives
        // the order the narrow phase stored them in.
        let inserted: Vec<[u32; 2]> = (swept.slot_of.iter())
            .map(|&k| swept.pairs[k as usize].ends)
            .collect();
        let local = &swept.local;
        let batches = coloring::color(
            inserted.len(),
            local.members.len(),
            |p| local.inv_mass[p as usize] > 0.0,
            |i, f| {
                f(inserted[i][0]);
                f(inserted[i][1]);
            },
        );
        for (k, &i) in batches.order.iter().enumerate() {
            assert_eq!(swept.slot_of[i as usize], k as u32);
        }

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
        let (swept, one_by_one) = (swept.contacts(), one_by_one.contacts());
        assert!(swept.iter().eq(one_by_one.iter()));
    }
}
