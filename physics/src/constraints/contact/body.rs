//! Body contacts: two points, each a fixed combination of particles (a vertex,
//! a point of an edge or of a face of a rigid hull, a sphere's centre) or a
//! fixed point of static geometry, kept at least `gap` apart along the
//! contact normal the narrow phase found (`collision/hulls.rs`).
//!
//! Derivation. With `x_a = Σ α_i p_i` and `x_b = Σ β_j q_j` (barycentric
//! weights on the features the points lie on) and `n` the unit normal from
//! `b` to `a`, the constraint is `C = (x_a - x_b + offset)·n - gap >= 0`, where
//! `offset` carries a fixed point of static geometry (zero between two
//! movable features). The normal is held for the substep: features turn
//! little in one substep, and a fixed normal keeps the projection exact for
//! translation.
//!
//! The correction is the seed's: the displacement of least mass-weighted
//! square norm `Σ m_i |Δp_i|²` that makes `C = 0`. On a side that is loose
//! particles (a sphere, a body that is not rigid) the displacements are free,
//! giving `Δp_i = w_i α_i λ n` with `λ = -C / (Σ α_i² w_i + Σ β_j² w_j)`. On a
//! side that is a rigid hull the body's own rods say its particles move as
//! one, so the minimum is taken over the body's rigid motions: a translation
//! `Δc` and a small turn `Δθ`, every particle moving by `Δc + Δθ × (p_i - c)`.
//! That minimum is `Δc = λ n / M`, `Δθ = I⁻¹ (r × n) λ` with `r = x - c` and
//! the side's inverse mass `1/M + (r × n)·I⁻¹(r × n)` in `λ`'s denominator:
//! the whole body answers the contact at once, instead of the feature's two
//! or three particles pushing into the rods that hold the rest. So one
//! iteration already moves the body as far as a contact needs, the rods are
//! left satisfied (to first order) rather than fought, and the normal
//! correction each contact accumulates is the load it carries, not the rods'
//! echo: what positional friction is measured against.
//!
//! Friction acts on the relative tangential motion of `x_a` and `x_b` since
//! the contact's anchor (where they were at the start of the substep, or,
//! for a contact kept from the last substep by its features, where static
//! friction first took hold), removed along its own direction with the same
//! rule. As projected
//! Gauss-Seidel clamps accumulated impulses, each contact keeps the sums of
//! its normal and tangential multipliers over the substep, clamps the
//! normal sum at zero (a point may give back what it pushed) and the
//! tangential sum to the friction cone of the normal one (its manifold's mean,
//! which a few iterations give before they give each point its share; `μs`
//! for a contact made sticking, `μk` for one made sliding): the friction is
//! measured against the load the contact carries, not against one
//! iteration's correction, so where a box starts to slide does not depend on
//! the iteration count. Restitution acts on the relative normal velocity
//! after the solve (on the previous positions). Every contact lists its particles explicitly
//! ([`BodyContact::particles`]).
//!
//! Persistence. Each contact carries the [`FeatureId`] of the features that
//! made it. A contact whose features touched in the last substep too, and
//! whose friction held there, keeps that contact's barycentric points and
//! anchor ([`BodyContactSet::begin`]): the same material points of both
//! bodies stay in contact while they stick, rather than the lower point
//! being found afresh under wherever the upper one slid to, so the residue
//! friction leaves in one substep is pulled back in the next instead of
//! adding up. Matching is by a sorted list of the last substep's features:
//! deterministic, no hashing.

use glam::{DMat3, DVec3};

use crate::constraints::{ConstraintSet, JacobiSlots};
use crate::material::Material;
use crate::particles::Particles;
use crate::settings::ConstraintOrder;

/// Most particles on one side of a body contact (a point of a triangle of a
/// face: three vertices).
pub const SIDE_POINTS: usize = 3;

const FRICTION_PASSES: usize = 3;
const NORMAL_PASSES: usize = 2;
const PATCH_FROM: u32 = 1;

/// No rigid body: a side of loose particles.
pub const LOOSE: u32 = u32::MAX;

/// One side of a body contact: up to [`SIDE_POINTS`] particles and their
/// barycentric weights (`count` of them used; none for static geometry), and
/// the rigid body (an index into [`BodyContactSet`]'s rigid bodies) whose
/// rigid motion answers it, or [`LOOSE`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Side {
    pub particles: [u32; SIDE_POINTS],
    pub weights: [f64; SIDE_POINTS],
    pub count: u8,
    pub body: u32,
}

impl Default for Side {
    fn default() -> Self {
        Self {
            particles: [0; SIDE_POINTS],
            weights: [0.0; SIDE_POINTS],
            count: 0,
            body: LOOSE,
        }
    }
}

impl Side {
    /// A side of one loose particle, weight 1.
    pub fn one(particle: u32) -> Self {
        Self {
            particles: [particle, 0, 0],
            weights: [1.0, 0.0, 0.0],
            count: 1,
            body: LOOSE,
        }
    }

    /// The used `(particle, weight)` pairs.
    pub fn weighted(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        (0..self.count as usize).map(|k| (self.particles[k] as usize, self.weights[k]))
    }

    fn at(&self, position: &[DVec3]) -> DVec3 {
        self.weighted()
            .fold(DVec3::ZERO, |acc, (p, w)| acc + position[p] * w)
    }

    /// The side's displacement over the substep.
    fn motion(&self, particles: &Particles, position: &[DVec3]) -> DVec3 {
        self.weighted().fold(DVec3::ZERO, |acc, (p, w)| {
            acc + (position[p] - particles.previous[p]) * w
        })
    }
}

/// A rigid body as the contact projection sees it: its particles, their
/// masses, and its inverse mass and inverse inertia (about its centre, in
/// world axes, taken when the substep's contacts were made).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct RigidBody {
    /// `members[start..start + count]` of the set.
    start: u32,
    count: u32,
    inv_mass: f64,
    inv_inertia: DMat3,
}

/// Which features made a contact: the two bodies or shapes it is between
/// (`pair`: a hull's or sphere's first particle, a static collider's index
/// with [`FeatureId::STATIC`] set) and the features on them (`features`:
/// faces, edges, vertices, packed by the narrow phase). Equal from one
/// substep to the next while the same features touch, as Box2D's
/// `b2ContactFeature` and rapier's `FeatureId`: what the set matches a new
/// contact to the last substep's by ([`BodyContactSet::begin`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct FeatureId {
    pub pair: [u32; 2],
    pub features: u64,
}

impl FeatureId {
    /// Set in a `pair` entry that is a static collider's index.
    pub const STATIC: u32 = 1 << 31;
}

/// A contact between two features.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyContact {
    /// The side pushed along `+normal`.
    pub a: Side,
    /// The side pushed along `-normal`.
    pub b: Side,
    /// Unit normal from `b` to `a`, fixed for the substep.
    pub normal: DVec3,
    /// `x_a - x_b` gets this added: a fixed point of static geometry on
    /// either side (zero between movable features).
    pub offset: DVec3,
    /// The distance to keep along the normal (radii of spheres).
    pub gap: f64,
    pub material: Material,
    /// Normal speed of approach when the contact was made (m/s, negative = closing).
    pub approach: f64,
    /// Normal correction accumulated this substep (m).
    pub depth: f64,
    /// The normal correction's multiplier accumulated this substep
    /// (`Σ λ`, kg·m: an impulse times the substep), the load friction holds against.
    pub normal_impulse: f64,
    /// The tangential multiplier friction holds (kg·m), within
    /// `friction_limit × normal_impulse`.
    pub tangent_impulse: DVec3,
    /// `μs` when the contact was made sticking, `μk` when sliding.
    pub friction_limit: f64,
    /// The contacts of one manifold (`[first, count]` in the set; count 0
    /// for a contact alone): friction holds against their mean load, which a
    /// few iterations give where they do not yet give each point's share.
    pub patch: [u32; 2],
    /// Factors on the inverse masses of side `a` and side `b` (stack mass
    /// scaling by height); `[1, 1]` when off.
    pub weight_scale: [f64; 2],
    /// Overlap at the start of the substep deeper than this (m) is separated
    /// before the solve, without adding velocity ([`BodyContactSet::stabilize`]).
    pub slop: f64,
    /// The features that made the contact.
    pub feature: FeatureId,
    /// The tangential part of `x_a - x_b + offset` where static friction
    /// took hold: friction holds the points' tangential offset to it, so
    /// what one substep's friction leaves sliding is taken back by the next
    /// while the contact is kept ([`BodyContactSet::begin`]).
    pub anchor: DVec3,
    /// Whether friction held within its cone at the last projection (the
    /// contact sticks: its points and anchor are kept into the next substep).
    pub held: bool,
}

impl BodyContact {
    /// A contact with nothing found or solved yet, for the narrow phase to
    /// fill in.
    pub(crate) fn unsolved() -> Self {
        Self {
            a: Side::default(),
            b: Side::default(),
            normal: DVec3::ZERO,
            offset: DVec3::ZERO,
            gap: 0.0,
            material: Material::default(),
            approach: 0.0,
            depth: 0.0,
            normal_impulse: 0.0,
            tangent_impulse: DVec3::ZERO,
            friction_limit: 0.0,
            patch: [0, 0],
            weight_scale: [1.0, 1.0],
            slop: 0.0,
            feature: FeatureId::default(),
            anchor: DVec3::ZERO,
            held: false,
        }
    }

    /// Every particle the contact's points lie on (a rigid side moves the
    /// rest of its body too: [`BodyContactSet::coupled`]).
    pub fn particles(&self) -> impl Iterator<Item = u32> + '_ {
        let a = &self.a.particles[..self.a.count as usize];
        let b = &self.b.particles[..self.b.count as usize];
        a.iter().chain(b).copied()
    }

    /// `C` now: negative when the features are closer than `gap`.
    pub fn separation(&self, position: &[DVec3]) -> f64 {
        self.offset_at(position).dot(self.normal) - self.gap
    }

    /// `x_a - x_b + offset` at `position`.
    fn offset_at(&self, position: &[DVec3]) -> DVec3 {
        self.a.at(position) - self.b.at(position) + self.offset
    }

    /// The part of `v` across the normal.
    fn tangential(&self, v: DVec3) -> DVec3 {
        v - self.normal * v.dot(self.normal)
    }
}

/// How one side answers a correction along a direction: its inverse mass
/// along it, and (rigid) the centre and the turn per unit of correction.
#[derive(Clone, Copy, Debug)]
struct Answer {
    inverse_mass: f64,
    /// The direction and the side's inverse-mass scale.
    direction: DVec3,
    scale: f64,
    /// Rigid: the body, the centre it turns about and its turn per unit of
    /// correction.
    rigid: Option<(u32, DVec3, DVec3)>,
}

/// The body contacts of one substep, and the rigid bodies they move.
#[derive(Debug, Default)]
pub struct BodyContactSet {
    pub(crate) contacts: Vec<BodyContact>,
    /// The last substep's contacts, and their features sorted (with each
    /// contact's index), to match this substep's to.
    previous: Vec<BodyContact>,
    previous_features: Vec<(FeatureId, u32)>,
    /// This substep's contacts that kept an earlier substep's points.
    kept: usize,
    /// The world changed since the last contacts were made: match none.
    forgotten: bool,
    pub(crate) bodies: Vec<RigidBody>,
    /// The rigid bodies' particles, and their masses, flat.
    pub(crate) members: Vec<u32>,
    masses: Vec<f64>,
    /// Each rigid body's centre in the current positions, while a sweep of
    /// [`ConstraintSet::project_all`] keeps it (`centres_live`).
    // PERF: a contact's answer needs its bodies' centres, a sum over their
    // particles; within a sweep only this set moves them, and a correction
    // moves a centre by exactly its translation (the turn is about it).
    centres: Vec<DVec3>,
    centres_live: bool,
    /// Sweeps so far: they alternate direction, so no contact is always last.
    sweeps: u32,
}

impl BodyContactSet {
    pub fn contacts(&self) -> &[BodyContact] {
        &self.contacts
    }

    /// Every particle contact `k` moves: its points' particles and, on a
    /// rigid side, the whole body.
    pub fn coupled(&self, k: usize) -> impl Iterator<Item = u32> + '_ {
        let c = &self.contacts[k];
        let side = |s: &Side| -> Vec<u32> {
            match self.bodies.get(s.body as usize) {
                Some(b) => self.members[b.start as usize..(b.start + b.count) as usize].to_vec(),
                None => s.particles[..s.count as usize].to_vec(),
            }
        };
        side(&c.a).into_iter().chain(side(&c.b))
    }

    /// How many of this substep's contacts kept the points and anchor of
    /// the last substep's contact of the same features.
    pub fn kept(&self) -> usize {
        self.kept
    }

    /// Empties the set for a substep's contacts; the last substep's are
    /// kept aside for [`Self::begin`]. Returns the emptied contact list for
    /// the narrow phase to fill.
    pub(crate) fn clear(&mut self) -> Vec<BodyContact> {
        std::mem::swap(&mut self.contacts, &mut self.previous);
        self.kept = 0;
        self.contacts.clear();
        self.bodies.clear();
        self.members.clear();
        self.masses.clear();
        std::mem::take(&mut self.contacts)
    }

    /// Drops the last substep's contacts: the world's bodies or colliders
    /// changed, so their features may name others now.
    pub(crate) fn forget(&mut self) {
        self.forgotten = true;
    }

    /// Takes the narrow phase's contacts for this substep and starts each
    /// ([`Self::start`]). With `persist`, a contact whose features made a
    /// contact in the last substep that ended holding (friction within its
    /// cone, carrying load) keeps that contact's points on both bodies, its
    /// anchor and its static friction: a resting point stays the same
    /// material point of each body instead of being found afresh where the
    /// last substep's small slide left it, so slides do not add up and the
    /// manifold does not shift under a resting stack.
    pub(crate) fn begin(
        &mut self,
        contacts: Vec<BodyContact>,
        particles: &Particles,
        (h, sticking): (f64, f64),
        persist: bool,
    ) {
        self.contacts = contacts;
        self.previous_features.clear();
        if persist && !std::mem::take(&mut self.forgotten) {
            self.previous_features.extend(
                self.previous
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| c.held)
                    .map(|(k, c)| (c.feature, k as u32)),
            );
            self.previous_features.sort_unstable();
        }
        let mut kept = 0;
        for c in &mut self.contacts {
            Self::start(c, particles, h, sticking);
            let found = self
                .previous_features
                .binary_search_by(|(f, _)| f.cmp(&c.feature))
                .ok();
            let Some(k) = found else { continue };
            let old = &self.previous[self.previous_features[k].1 as usize];
            // Past the slop, what moved the points apart was not a substep's
            // residue (a teleport, an impulse): take hold afresh.
            let slid = c.tangential(old.offset_at(&particles.previous) - old.anchor);
            if slid.length() > c.slop {
                continue;
            }
            // The points' particles and weights, not the bodies' indices:
            // those are this substep's.
            for (side, old) in [(&mut c.a, &old.a), (&mut c.b, &old.b)] {
                side.particles = old.particles;
                side.weights = old.weights;
                side.count = old.count;
            }
            c.offset = old.offset;
            c.anchor = old.anchor;
            c.friction_limit = c.material.friction().static_friction;
            kept += 1;
        }
        self.kept = kept;
    }

    /// Registers a rigid body of `particles` for this substep: its masses
    /// and inertia from the positions now. Returns its index, or [`LOOSE`]
    /// when a particle is immovable (then its sides stay loose).
    pub(crate) fn add_body(&mut self, particles: &[u32], all: &Particles) -> u32 {
        if particles.iter().any(|&p| all.inv_mass[p as usize] == 0.0) {
            return LOOSE;
        }
        let start = self.members.len() as u32;
        let mut total = 0.0;
        let origin = all.position[particles[0] as usize];
        let mut moment = DVec3::ZERO;
        for &p in particles {
            let m = 1.0 / all.inv_mass[p as usize];
            self.members.push(p);
            self.masses.push(m);
            total += m;
            moment += (all.position[p as usize] - origin) * m;
        }
        let centre = origin + moment / total;
        let mut inertia = DMat3::ZERO;
        for &p in particles {
            let m = 1.0 / all.inv_mass[p as usize];
            let r = all.position[p as usize] - centre;
            inertia += (DMat3::IDENTITY * r.length_squared() - outer(r, r)) * m;
        }
        let inv_inertia = if inertia.determinant().abs() > 1e-300 {
            inertia.inverse()
        } else {
            DMat3::ZERO
        };
        self.bodies.push(RigidBody {
            start,
            count: particles.len() as u32,
            inv_mass: 1.0 / total,
            inv_inertia,
        });
        (self.bodies.len() - 1) as u32
    }

    fn centre(&self, body: &RigidBody, position: &[DVec3]) -> DVec3 {
        let range = body.start as usize..(body.start + body.count) as usize;
        let origin = position[self.members[range.start] as usize];
        let moment = self.members[range.clone()]
            .iter()
            .zip(&self.masses[range])
            .fold(DVec3::ZERO, |acc, (&p, &m)| {
                acc + (position[p as usize] - origin) * m
            });
        origin + moment * body.inv_mass
    }

    /// Where a rigid `side` sits on its body in `position`: the body's centre
    /// and the side's point (`None` for a loose side).
    fn lever(&self, side: &Side, position: &[DVec3]) -> Option<(DVec3, DVec3)> {
        self.bodies.get(side.body as usize).map(|body| {
            let centre = if self.centres_live {
                self.centres[side.body as usize]
            } else {
                self.centre(body, position)
            };
            (centre, side.at(position))
        })
    }

    /// How `side` answers a correction along `direction` (unit).
    fn answer(
        &self,
        side: &Side,
        direction: DVec3,
        position: &[DVec3],
        inv_mass: &[f64],
        scale: f64,
    ) -> Answer {
        self.answer_about(side, self.lever(side, position), direction, inv_mass, scale)
    }

    /// [`Self::answer`] with the side's [`Self::lever`] already found.
    // PERF: friction asks twice per contact (to measure, then to move) on
    // the same positions; the centre is a sum over the body's particles.
    fn answer_about(
        &self,
        side: &Side,
        lever: Option<(DVec3, DVec3)>,
        direction: DVec3,
        inv_mass: &[f64],
        scale: f64,
    ) -> Answer {
        match (lever, self.bodies.get(side.body as usize)) {
            (Some((centre, point)), Some(body)) => {
                let arm = (point - centre).cross(direction);
                let turn = body.inv_inertia * arm * scale;
                Answer {
                    inverse_mass: body.inv_mass * scale + arm.dot(turn),
                    direction,
                    scale,
                    rigid: Some((side.body, centre, turn)),
                }
            }
            _ => Answer {
                inverse_mass: side
                    .weighted()
                    .map(|(p, w)| w * w * inv_mass[p] * scale)
                    .sum(),
                direction,
                scale,
                rigid: None,
            },
        }
    }

    /// Moves `side` in `target` by a correction `lambda` as `answer` says;
    /// a rigid side turns about `centre` (its centre in `target`).
    fn shift(
        &self,
        side: &Side,
        answer: &Answer,
        target: &mut [DVec3],
        inv_mass: &[f64],
        lambda: f64,
        centre: Option<DVec3>,
    ) {
        match answer.rigid {
            None => {
                for (p, w) in side.weighted() {
                    target[p] += answer.direction * (w * inv_mass[p] * answer.scale * lambda);
                }
            }
            Some((body, at, turn)) => {
                let centre = centre.unwrap_or(at);
                let body = &self.bodies[body as usize];
                let translation = answer.direction * (body.inv_mass * answer.scale * lambda);
                let rotation = turn * lambda;
                for &p in &self.members[body.start as usize..(body.start + body.count) as usize] {
                    let p = p as usize;
                    target[p] += translation + rotation.cross(target[p] - centre);
                }
            }
        }
    }

    /// [`Self::shift`] of the current positions, keeping a live centre.
    fn apply(&mut self, side: &Side, answer: &Answer, particles: &mut Particles, lambda: f64) {
        self.shift(
            side,
            answer,
            &mut particles.position,
            &particles.inv_mass,
            lambda,
            None,
        );
        if let (true, Some((body, _, _))) = (self.centres_live, answer.rigid) {
            let inv_mass = self.bodies[body as usize].inv_mass;
            self.centres[body as usize] += answer.direction * (inv_mass * answer.scale * lambda);
        }
    }

    /// The normal projection of contact `k`; returns the violation before it
    /// (the correction it made).
    fn push_apart(&mut self, k: usize, particles: &mut Particles) -> f64 {
        let c = self.contacts[k];
        let error = c.separation(&particles.position);
        if error >= 0.0 && c.normal_impulse <= 0.0 {
            return 0.0;
        }
        let [sa, sb] = c.weight_scale;
        let n = c.normal;
        let inv_mass = &particles.inv_mass;
        let ra = self.answer(&c.a, n, &particles.position, inv_mass, sa);
        let rb = self.answer(&c.b, -n, &particles.position, inv_mass, sb);
        let denominator = ra.inverse_mass + rb.inverse_mass;
        if denominator <= 0.0 {
            return 0.0;
        }
        // The substep's sum is clamped, not each correction: a contact
        // whose point another contact's turn lifted clear gives back what
        // it pushed this substep (down to zero). Clamping each correction
        // alone leaves the first corner of a face on a plane to tilt the
        // body up on its own, the others lifted clear, and the tilt grows
        // as the step's fall (g h²): a box at rest rocks at 6 Hz.
        let total = (c.normal_impulse - error / denominator).max(0.0);
        let lambda = total - c.normal_impulse;
        if lambda == 0.0 {
            return 0.0;
        }
        self.apply(&c.a, &ra, particles, lambda);
        self.apply(&c.b, &rb, particles, lambda);
        let correction = lambda * denominator;
        self.contacts[k].depth += correction;
        self.contacts[k].normal_impulse = total;
        correction.abs()
    }

    /// The friction of contact `k`: Coulomb's cone on the accumulated
    /// multipliers, as projected Gauss-Seidel clamps accumulated impulses.
    fn hold(&mut self, k: usize, particles: &mut Particles) {
        let c = self.contacts[k];
        let [first, count] = c.patch;
        let load = if count > PATCH_FROM {
            // The mean over the points that carry load.
            let patch = &self.contacts[first as usize..(first + count) as usize];
            let mean = |f: fn(&BodyContact) -> f64| {
                let (sum, n) = patch
                    .iter()
                    .map(f)
                    .filter(|&l| l > 0.0)
                    .fold((0.0, 0u32), |(s, n), l| (s + l, n + 1));
                if n > 0 { sum / f64::from(n) } else { 0.0 }
            };
            mean(|c| c.normal_impulse)
        } else {
            c.normal_impulse
        };
        // Only the points that carry load hold (the patch's friction is then
        // its mean load times the points that carry it), and a point another
        // point's turn lifted clear gives back the friction it held.
        let carries = load > 0.0 && c.normal_impulse > 0.0;
        if !carries && c.tangent_impulse == DVec3::ZERO {
            self.contacts[k].held = false;
            return;
        }
        // The slide since the anchor: this substep's tangential motion, and
        // what earlier substeps of a kept contact left.
        let tangential = c.tangential(c.offset_at(&particles.position) - c.anchor);
        let length = tangential.length();
        let [sa, sb] = c.weight_scale;
        let inv_mass = &particles.inv_mass;
        // The impulse that would stop the tangential motion, added to what
        // this contact already holds, within the friction cone of its load.
        let mut wanted = c.tangent_impulse;
        let levers_now = |set: &Self| {
            (
                set.lever(&c.a, &particles.position),
                set.lever(&c.b, &particles.position),
            )
        };
        let mut levers = None;
        if length > 0.0 {
            let levers = *levers.insert(levers_now(self));
            let t = tangential / length;
            let ta = self.answer_about(&c.a, levers.0, -t, inv_mass, sa);
            let tb = self.answer_about(&c.b, levers.1, t, inv_mass, sb);
            let w = ta.inverse_mass + tb.inverse_mass;
            if w > 0.0 {
                wanted -= t * (length / w);
            }
        }
        let size = wanted.length();
        let limit = if carries {
            c.friction_limit * load
        } else {
            0.0
        };
        self.contacts[k].held = carries && size <= limit;
        if size > limit {
            wanted *= limit / size;
        }
        let change = wanted - c.tangent_impulse;
        let amount = change.length();
        if amount <= 0.0 {
            return;
        }
        let levers = levers.unwrap_or_else(|| levers_now(self));
        self.contacts[k].tangent_impulse = wanted;
        let d = change / amount;
        let da = self.answer_about(&c.a, levers.0, d, inv_mass, sa);
        let db = self.answer_about(&c.b, levers.1, -d, inv_mass, sb);
        self.apply(&c.a, &da, particles, amount);
        self.apply(&c.b, &db, particles, amount);
    }

    /// One projection of contact `k` with its friction; returns the violation before it.
    fn project(&mut self, k: usize, particles: &mut Particles) -> f64 {
        let violation = self.push_apart(k, particles);
        self.hold(k, particles);
        violation
    }

    /// Before the solve: separates what already overlapped by more than the
    /// contact's slop at the start of the substep (a scene that made two
    /// bodies inside each other) by moving the previous positions and the
    /// predicted ones alike, so the separation adds no velocity: the solve
    /// that follows corrects only this substep's motion (Macklin et al. 2014,
    /// §5, pre-stabilisation). One sweep: what remains goes at the next
    /// substep. Shallower overlap, what resting contacts keep, is the solve's:
    /// moving it this way would also slide the bodies unseen by friction,
    /// which measures motion from the previous positions.
    pub(crate) fn stabilize(&mut self, particles: &mut Particles) {
        for k in 0..self.contacts.len() {
            let c = self.contacts[k];
            let error = c.separation(&particles.previous) + c.slop;
            if error >= 0.0 {
                continue;
            }
            let [sa, sb] = c.weight_scale;
            let n = c.normal;
            let ra = self.answer(&c.a, n, &particles.previous, &particles.inv_mass, sa);
            let rb = self.answer(&c.b, -n, &particles.previous, &particles.inv_mass, sb);
            let denominator = ra.inverse_mass + rb.inverse_mass;
            if denominator <= 0.0 {
                continue;
            }
            let lambda = -error / denominator;
            for (side, answer) in [(&c.a, &ra), (&c.b, &rb)] {
                let centre = self
                    .bodies
                    .get(side.body as usize)
                    .map(|b| self.centre(b, &particles.position));
                let inv_mass = &particles.inv_mass;
                self.shift(
                    side,
                    answer,
                    &mut particles.previous,
                    inv_mass,
                    lambda,
                    None,
                );
                self.shift(
                    side,
                    answer,
                    &mut particles.position,
                    inv_mass,
                    lambda,
                    centre,
                );
            }
        }
    }

    /// The relative normal velocity of contact `c`'s points over a substep `h`.
    pub(crate) fn normal_velocity(c: &BodyContact, particles: &Particles, h: f64) -> f64 {
        let position = &particles.position;
        (c.a.motion(particles, position) - c.b.motion(particles, position)).dot(c.normal) / h
    }

    /// Sets a new contact's approach speed and whether it slides: its points
    /// move apart tangentially faster than `sticking` (m/s, which covers what
    /// one substep of gravity adds to a body at rest). A sliding contact's
    /// friction holds within `μk` of its load, a sticking one's within `μs`.
    fn start(c: &mut BodyContact, particles: &Particles, h: f64, sticking: f64) {
        let position = &particles.position;
        let relative = (c.a.motion(particles, position) - c.b.motion(particles, position)) / h;
        c.approach = relative.dot(c.normal);
        let tangential = (relative - c.normal * c.approach).length();
        c.anchor = c.tangential(c.offset_at(&particles.previous));
        let friction = c.material.friction();
        c.friction_limit = if tangential > sticking {
            friction.kinetic_friction
        } else {
            friction.static_friction
        };
    }

    /// After the solve: impacts with restitution bounce back at `e` times
    /// their approach speed (on previous positions, as the sphere contacts do).
    pub(crate) fn restitution(&self, particles: &mut Particles, h: f64, threshold: f64) {
        for c in &self.contacts {
            if c.material.restitution <= 0.0 || c.approach > -threshold || c.depth <= 0.0 {
                continue;
            }
            let [sa, sb] = c.weight_scale;
            let n = c.normal;
            let ra = self.answer(&c.a, n, &particles.position, &particles.inv_mass, sa);
            let rb = self.answer(&c.b, -n, &particles.position, &particles.inv_mass, sb);
            let denominator = ra.inverse_mass + rb.inverse_mass;
            if denominator <= 0.0 {
                continue;
            }
            let now = Self::normal_velocity(c, particles, h);
            let wanted = -c.material.restitution * c.approach;
            let lambda = (wanted - now) * h / denominator;
            // Moving the previous positions back by `x` adds `x / h` of
            // velocity; a rigid side's previous positions turn about their
            // own centre.
            for (side, answer) in [(&c.a, &ra), (&c.b, &rb)] {
                let centre = self
                    .bodies
                    .get(side.body as usize)
                    .map(|b| self.centre(b, &particles.previous));
                self.shift(
                    side,
                    answer,
                    &mut particles.previous,
                    &particles.inv_mass,
                    -lambda,
                    centre,
                );
            }
        }
    }
}

fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

impl ConstraintSet for BodyContactSet {
    fn name(&self) -> &'static str {
        "body_contact"
    }
    fn len(&self) -> usize {
        self.contacts.len()
    }
    fn prepare(&mut self, _particles: &Particles, _order: ConstraintOrder) {}
    fn couple(&self, join: &mut dyn FnMut(u32, u32)) {
        // Every particle a contact moves, on either side, rests and wakes with
        // the others (a static side has none).
        for c in &self.contacts {
            let (a, b) = (&c.a, &c.b);
            let mut moved = a.particles[..usize::from(a.count)]
                .iter()
                .chain(&b.particles[..usize::from(b.count)]);
            if let Some(&first) = moved.next() {
                moved.for_each(|&p| join(first, p));
            }
        }
    }
    fn project_all(&mut self, particles: &mut Particles) -> f64 {
        let mut largest = 0.0f64;
        let count = self.contacts.len();
        let forward = self.sweeps.is_multiple_of(2);
        self.sweeps = self.sweeps.wrapping_add(1);
        // Other kinds moved the bodies since the last sweep.
        let mut centres = std::mem::take(&mut self.centres);
        centres.clear();
        centres.extend(
            self.bodies
                .iter()
                .map(|b| self.centre(b, &particles.position)),
        );
        self.centres = centres;
        self.centres_live = true;
        for pass in 0..NORMAL_PASSES {
            let forward = forward == pass.is_multiple_of(2);
            for i in 0..count {
                let k = if forward { i } else { count - 1 - i };
                let correction = self.push_apart(k, particles);
                if pass == 0 {
                    largest = largest.max(correction);
                }
            }
        }
        for _ in 0..FRICTION_PASSES {
            for i in 0..count {
                let k = if forward { i } else { count - 1 - i };
                self.hold(k, particles);
            }
        }
        self.centres_live = false;
        largest
    }
    fn project_one(&mut self, index: usize, particles: &mut Particles) -> f64 {
        self.project(index, particles)
    }
    fn violation(&self, index: usize, particles: &Particles) -> f64 {
        (-self.contacts[index].separation(&particles.position)).max(0.0)
    }
    fn jacobi_slots(&self, out: &mut JacobiSlots) {
        for k in 0..self.contacts.len() {
            out.push(self.coupled(k));
        }
    }
    fn jacobi_corrections(&self, particles: &Particles, out: &mut [DVec3]) -> f64 {
        let mut largest = 0.0f64;
        let mut offset = 0;
        let mut moved = particles.position.clone();
        for (k, c) in self.contacts.iter().enumerate() {
            let coupled: Vec<u32> = self.coupled(k).collect();
            let slots = &mut out[offset..offset + coupled.len()];
            offset += coupled.len();
            slots.iter_mut().for_each(|s| *s = DVec3::ZERO);
            let error = c.separation(&particles.position);
            if error >= 0.0 {
                continue;
            }
            let [sa, sb] = c.weight_scale;
            let (n, inv_mass) = (c.normal, &particles.inv_mass);
            let ra = self.answer(&c.a, n, &particles.position, inv_mass, sa);
            let rb = self.answer(&c.b, -n, &particles.position, inv_mass, sb);
            let denominator = ra.inverse_mass + rb.inverse_mass;
            if denominator <= 0.0 {
                continue;
            }
            let lambda = -error / denominator;
            // Each slot is its particle's displacement by this contact alone.
            for &p in &coupled {
                moved[p as usize] = particles.position[p as usize];
            }
            self.shift(&c.a, &ra, &mut moved, inv_mass, lambda, None);
            self.shift(&c.b, &rb, &mut moved, inv_mass, lambda, None);
            for (slot, &p) in slots.iter_mut().zip(&coupled) {
                *slot = moved[p as usize] - particles.position[p as usize];
                moved[p as usize] = particles.position[p as usize];
            }
            largest = largest.max(-error);
        }
        largest
    }
}
