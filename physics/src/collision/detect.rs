//! Per-world collision state and contact generation, run once per substep after
//! integration: swept tests against static colliders, then static contacts,
//! rigid hulls' contacts (`hulls.rs`), then sphere–sphere contacts from the
//! broad phase.

use glam::DVec3;
use rayon::prelude::*;

use super::hulls::{Hulls, Search};
use super::pairs::{PARALLEL_WALK_FROM, PairCache, SKIN, WALK_CHUNK};
use crate::constraints::ConstraintStore;
use crate::constraints::contact::{
    BodyContactSet, ContactSet, Local, NewContact, Pair, StaticContact, StaticContactSet,
};
use crate::material::Material;
use crate::particles::Particles;
use crate::settings::ConstraintOrder;
use crate::shapes::Shape;
use crate::springs::SpringSet;

/// How collisions are found.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CollisionSettings {
    /// Contacts are made for pairs closer than `(1 + margin) × (r_a + r_b)` (and
    /// static contacts within `margin × r` of touching), so a contact made at the
    /// start of a substep still exists when the iterations push things together.
    pub margin: f64,
    /// Let particles joined by a constraint or spring collide with each other.
    pub collide_connected: bool,
    /// Impacts slower than this (m/s) do not bounce, so resting contacts stay at rest.
    pub restitution_threshold: f64,
    /// Stack mass scaling `k` (1/m), as in Macklin et al. 2014 (§5.2): within a
    /// sphere–sphere contact each particle's inverse mass is scaled by
    /// `exp(k · height)`, so the lower one counts as heavier and a tall pile is
    /// held up from the bottom in few iterations. 0 turns it off (exact momentum).
    pub stack_mass_scaling: f64,
    /// Rigid contacts made by the same features in consecutive substeps keep
    /// their points on both bodies and the anchor of their static friction
    /// (`constraints/contact/body.rs`, "Persistence"), so resting stacks do not
    /// creep. Off finds every contact afresh each substep.
    pub persistent_contacts: bool,
}

impl Default for CollisionSettings {
    fn default() -> Self {
        Self {
            margin: 0.25,
            collide_connected: false,
            restitution_threshold: 0.5,
            stack_mass_scaling: 0.0,
            persistent_contacts: true,
        }
    }
}

/// Collision data of a world. Empty (and skipped) when the scene has no
/// colliding particles and no static colliders.
#[derive(Debug, Default)]
pub struct CollisionState {
    pub settings: CollisionSettings,
    /// Particle indices with radius > 0: they collide with each other.
    members: Vec<u32>,
    largest_radius: f64,
    /// Collision group per particle (0 = none); equal non-zero groups do not collide.
    pub(crate) group: Option<Vec<u32>>,
    /// Material index per particle into `materials` (0 = the default material).
    pub(crate) material: Option<Vec<u16>>,
    pub(crate) materials: Vec<Material>,
    /// Per particle, the sorted particles joined to it by a constraint or spring.
    joined_start: Vec<u32>,
    joined: Vec<u32>,
    /// The broad phase's candidate pairs, kept while nobody moved half a skin.
    pairs: PairCache,
    /// The world's up (against gravity), for stack mass scaling.
    pub(crate) up: DVec3,
    /// The magnitude of gravity (m/s²).
    pub(crate) gravity: f64,
    /// The rigid hulls and the static shapes they meet as shapes.
    hulls: Hulls,
}

impl CollisionState {
    /// Whether any particle–particle collision can happen.
    pub fn has_members(&self) -> bool {
        self.members.len() >= 2
    }

    /// The colliding particles (radius > 0), in particle order.
    pub(crate) fn members(&self) -> &[u32] {
        &self.members
    }

    pub(crate) fn material_of(&self, particle: usize) -> Material {
        match &self.material {
            Some(m) => self.materials[m[particle] as usize],
            None => self.materials.first().copied().unwrap_or_default(),
        }
    }

    /// Rebuilds members and the joined-pairs index (after the world changed).
    pub(crate) fn prepare(
        &mut self,
        particles: &Particles,
        constraints: &mut ConstraintStore,
        springs: Option<&SpringSet>,
        bodies: &crate::bodies::BodySet,
    ) {
        let colliders = constraints
            .static_contact
            .as_ref()
            .map_or(&[][..], |s| s.colliders());
        self.hulls.build(bodies, particles.len(), colliders);
        if self.hulls.is_empty() {
            constraints.body_contact = None;
        } else {
            // The hulls and colliders the last contacts' features name may
            // have changed.
            constraints
                .body_contact
                .get_or_insert_with(Default::default)
                .forget();
        }
        if self.materials.is_empty() {
            self.materials.push(Material::default());
        }
        self.pairs.forget();
        self.members = (0..particles.len() as u32)
            .filter(|&i| particles.radius[i as usize] > 0.0)
            .collect();
        self.largest_radius = self
            .members
            .iter()
            .map(|&i| particles.radius[i as usize])
            .fold(0.0, f64::max);
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        if !self.settings.collide_connected && self.has_members() {
            let mut add = |a: u32, b: u32| {
                pairs.push((a, b));
                pairs.push((b, a));
            };
            for set in [
                constraints.distance.as_ref().map(|s| s.constraints()),
                constraints.min_distance.as_ref().map(|s| s.constraints()),
                constraints.max_distance.as_ref().map(|s| s.constraints()),
            ]
            .into_iter()
            .flatten()
            {
                set.iter().for_each(|c| add(c.a, c.b));
            }
            if let Some(angles) = &constraints.angle {
                for c in angles.constraints() {
                    add(c.a, c.b);
                    add(c.b, c.c);
                    add(c.a, c.c);
                }
            }
            if let Some(springs) = springs {
                springs.springs.iter().for_each(|s| add(s.a, s.b));
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        self.joined_start = vec![0; particles.len() + 1];
        for &(a, _) in &pairs {
            self.joined_start[a as usize + 1] += 1;
        }
        for i in 0..particles.len() {
            self.joined_start[i + 1] += self.joined_start[i];
        }
        self.joined = pairs.into_iter().map(|(_, b)| b).collect();
    }

    fn joined(&self, a: u32, b: u32) -> bool {
        let range =
            self.joined_start[a as usize] as usize..self.joined_start[a as usize + 1] as usize;
        self.joined[range].binary_search(&b).is_ok()
    }

    fn same_group(&self, a: u32, b: u32) -> bool {
        self.group.as_ref().is_some_and(|g| {
            let (ga, gb) = (g[a as usize], g[b as usize]);
            ga != 0 && ga == gb
        })
    }
}

/// Moves every fast particle back to where its sweep first touches a static
/// collider when the discrete contact at its end point could not bring it back
/// (continuous detection, so it cannot tunnel). A particle whose end point is
/// inside a shape with the outward normal facing back along its motion is left
/// to the contact: that keeps sliding contacts sliding.
pub(crate) fn sweep_statics(
    particles: &mut Particles,
    statics: &StaticContactSet,
    state: &CollisionState,
) {
    if statics.colliders.is_empty() {
        return;
    }
    for i in 0..particles.len() {
        if particles.inv_mass[i] == 0.0 {
            continue;
        }
        let (from, to, radius) = (
            particles.previous[i],
            particles.position[i],
            particles.radius[i],
        );
        let motion = to - from;
        // Slow particles are caught by their contacts; sweeping them costs for nothing.
        if motion.length() <= radius.max(1.0e-3) {
            continue;
        }
        let first = statics
            .colliders
            .iter()
            // Hulls meet these shapes with speculative contacts of their own.
            .filter(|_| !state.hulls.owns(i))
            .filter(|(shape, _)| {
                let (distance, normal) = shape.distance(to);
                let recoverable = distance < radius && normal.dot(motion) <= 0.0;
                !recoverable
            })
            .filter_map(|(shape, _)| shape.sweep(from, to, radius))
            .fold(f64::INFINITY, f64::min);
        if first.is_finite() {
            particles.position[i] = from + motion * first;
        }
    }
}

/// Static contacts: every movable particle within reach of a collider,
/// collider by collider in particle order. From [`PARALLEL_WALK_FROM`]
/// particles each collider's are found in ranges of [`WALK_CHUNK`]
/// particles on the rayon pool and joined in range order: the same list.
pub(crate) fn static_contacts(
    particles: &Particles,
    state: &CollisionState,
    statics: &mut StaticContactSet,
    h: f64,
) {
    let StaticContactSet {
        colliders,
        contacts,
    } = statics;
    contacts.clear();
    let n = particles.len();
    // Each collider by reference: a copy of its shape and material per
    // substep costs more than a lone particle's test against it.
    for (k, (shape, material)) in colliders.iter().enumerate() {
        let near = |range: std::ops::Range<usize>, out: &mut Vec<StaticContact>| {
            static_contacts_of(particles, state, (k, shape, material), range, h, out)
        };
        if n < PARALLEL_WALK_FROM {
            near(0..n, contacts);
            continue;
        }
        let starts: Vec<usize> = (0..n).step_by(WALK_CHUNK).collect();
        let found: Vec<Vec<StaticContact>> = starts
            .par_iter()
            .map(|&from| {
                let mut out = Vec::new();
                near(from..(from + WALK_CHUNK).min(n), &mut out);
                out
            })
            .collect();
        found
            .into_iter()
            .for_each(|f| contacts.extend_from_slice(&f));
    }
}

/// Collider `k`'s contacts with the particles of `range`, onto `out`.
fn static_contacts_of(
    particles: &Particles,
    state: &CollisionState,
    (k, shape, material): (usize, &Shape, &Material),
    range: std::ops::Range<usize>,
    h: f64,
    out: &mut Vec<StaticContact>,
) {
    let margin = state.settings.margin;
    let bounds = shape.bounds();
    // Hulls meet every static shape as a shape (`hulls.rs`), not corner
    // by corner.
    for i in range {
        if particles.inv_mass[i] == 0.0 || state.hulls.owns(i) {
            continue;
        }
        let p = particles.position[i];
        let radius = particles.radius[i];
        let reach = radius * (1.0 + margin) + 1.0e-3;
        if let Some((lo, hi)) = bounds
            && ((p - (lo - reach)).min_element() < 0.0 || ((hi + reach) - p).min_element() < 0.0)
        {
            continue;
        }
        let (distance, n) = shape.distance(p);
        if distance < reach {
            let velocity = (p - particles.previous[i]) / h;
            out.push(StaticContact {
                particle: i as u32,
                collider: k as u32,
                material: material.combine(&state.material_of(i)),
                approach: velocity.dot(n),
                depth: 0.0,
            });
        }
    }
}

/// From this many candidate pairs they are tested in ranges of
/// [`TEST_CHUNK`] on the rayon pool, each range's contacts kept apart and
/// all of them then stored in range order: the same contacts in the same
/// order as one pass, for any number of threads. Below it one pass makes
/// and stores them as it goes (no buffer, no task).
const PARALLEL_TEST_FROM: usize = 4096;
const TEST_CHUNK: usize = 2048;

/// What deciding whether two spheres touch reads, besides the copy.
struct PairTest<'a> {
    state: &'a CollisionState,
    /// The combined material of every pair, when there are no per-particle ones.
    uniform: Option<Material>,
    any_joined: bool,
    margin: f64,
    h: f64,
}

impl PairTest<'_> {
    /// The contact of particles `a` and `b` (at entries `ea` and `eb` of the
    /// copy `local`), if they are close enough and may collide.
    #[inline]
    fn contact(&self, local: &Local, [a, b]: [u32; 2], [ea, eb]: [u32; 2]) -> Option<NewContact> {
        let state = self.state;
        let (ea, eb) = (ea as usize, eb as usize);
        let reach = local.radius[ea] + local.radius[eb];
        let delta = local.position[ea] - local.position[eb];
        let margin = self.margin;
        if delta.length_squared() >= (reach * margin) * (reach * margin) {
            return None;
        }
        if (local.inv_mass[ea] == 0.0 && local.inv_mass[eb] == 0.0)
            || state.same_group(a, b)
            || (self.any_joined && state.joined(a, b))
        {
            return None;
        }
        let n = crate::math::normalize_or(delta, DVec3::X);
        let relative = (delta - (local.previous[ea] - local.previous[eb])) / self.h;
        let weight_scale = if state.settings.stack_mass_scaling > 0.0 {
            // Relative to the pair's mid-height, so no factor can overflow.
            let rise = delta.dot(state.up) * 0.5 * state.settings.stack_mass_scaling;
            [rise.exp(), (-rise).exp()]
        } else {
            [1.0, 1.0]
        };
        let material = self.uniform.unwrap_or_else(|| {
            state
                .material_of(a as usize)
                .combine(&state.material_of(b as usize))
        });
        Some(NewContact {
            pair: Pair {
                ends: [ea as u32, eb as u32],
                reach,
                weight_scale,
                friction: material.friction(),
            },
            approach: relative.dot(n),
            restitution: material.restitution,
        })
    }
}

/// Sphere–sphere contacts from the broad phase among `members` (the
/// colliding particles, or the awake ones when some sleep), coloured for
/// `order` as they are made.
pub(crate) fn particle_contacts(
    particles: &Particles,
    state: &mut CollisionState,
    members: Option<&[u32]>,
    contacts: &mut ContactSet,
    order: ConstraintOrder,
    h: f64,
) {
    let cell = 2.0 * state.largest_radius * (1.0 + state.settings.margin);
    let mut cache = std::mem::take(&mut state.pairs);
    cache.update(
        &particles.position,
        members.unwrap_or(&state.members),
        cell,
        SKIN * state.largest_radius,
    );
    // The narrow phase reads the cell-ordered copy the solve will use.
    contacts
        .local
        .fill(particles, cache.entries(), cache.positions());
    let test = PairTest {
        state,
        // Without per-particle materials every contact has the same one.
        uniform: state.material.is_none().then(|| {
            let m = state.material_of(0);
            m.combine(&m)
        }),
        any_joined: !state.joined.is_empty(),
        margin: 1.0 + state.settings.margin,
        h,
    };
    let candidates = cache.pairs();
    if candidates.len() < PARALLEL_TEST_FROM {
        let mut found = contacts.build(order);
        for &(pair, at) in candidates {
            if let Some(c) = test.contact(found.local(), pair, at) {
                found.push(c);
            }
        }
        found.finish();
    } else {
        let local = &contacts.local;
        let made: Vec<Vec<NewContact>> = candidates
            .par_chunks(TEST_CHUNK)
            .map(|chunk| {
                chunk
                    .iter()
                    .filter_map(|&(pair, at)| test.contact(local, pair, at))
                    .collect()
            })
            .collect();
        let mut found = contacts.build(order);
        made.into_iter().flatten().for_each(|c| found.push(c));
        found.finish();
    }
    state.pairs = cache;
}

/// Body contacts: rigid hulls against each other, static boxes and spheres,
/// and free spheres.
pub(crate) fn body_contacts(
    particles: &Particles,
    state: &mut CollisionState,
    contacts: &mut BodyContactSet,
    h: f64,
) {
    let mut hulls = std::mem::take(&mut state.hulls);
    let materials = |i: usize| state.material_of(i);
    let same_group = |a: u32, b: u32| state.same_group(a, b);
    let search = Search {
        spheres: &state.members,
        materials: &materials,
        margin: state.settings.margin,
        up: state.up,
        stack_mass_scaling: state.settings.stack_mass_scaling,
        same_group: &same_group,
        h,
        // A resting body's predicted motion holds one substep of gravity.
        sticking: 0.01 + 1.5 * state.gravity * h,
        persist: state.settings.persistent_contacts,
    };
    hulls.detect(particles, contacts, &search);
    state.hulls = hulls;
}
