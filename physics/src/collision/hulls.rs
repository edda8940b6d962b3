//! The narrow phase of rigid hulls: every rigid body against every other
//! near it (a separating-axis manifold of up to four points,
//! [`polytope::manifold`]), against static boxes (the same test, the box's
//! corners fixed) and static spheres, and free spheres against hulls (the
//! hull's point nearest the sphere's centre), and capsule limbs (a ragdoll's
//! arms and legs, [`Body::limbs`](crate::bodies::Body::limbs)) of different
//! collision groups against each other where they reach deepest into each
//! other (limbs sharing a particle, joined at a joint, do not meet) and
//! against hulls along their length. Each contact is a
//! [`BodyContact`] between barycentric combinations of particles, solved by
//! `constraints/contact/body.rs`.
//!
//! Contacts are found on the positions at the start of the substep (where the
//! last solve left things, apart) and kept when the features could meet by
//! its end: the reach of a pair is a small slop plus how far the particles of
//! both moved in this substep's prediction. The solve then holds them apart
//! at the predicted positions, so a body that would cross another in one
//! substep is stopped at the surface it found first (speculative contacts:
//! fast boxes do not tunnel through planks or each other). Two bodies made
//! inside each other separate along the axis of least overlap.
//!
//! Every contact is named by the pair it is between and the features that
//! made it ([`FeatureId`]: a manifold point's faces, edges or vertices from
//! [`polytope`], a plane contact's vertex, a capsule's ball), so the contact
//! set can keep a resting contact's points from one substep to the next.

use glam::DVec3;

use super::grid::SpatialHash;
use super::polytope::{self, Frame, Manifold, Topology, Weights};
use crate::bodies::{BodySet, Face};
use crate::constraints::contact::{BodyContact, BodyContactSet, FeatureId, LOOSE, Side};
use crate::material::Material;
use crate::particles::Particles;
use crate::shapes::{Shape, closest_on_segment};

/// Overlap at the start of a substep beyond this fraction of the smaller
/// body is separated before the solve, without adding velocity.
const STABILIZE: f64 = 0.005;

/// A rigid body's hull: its particles (local vertex `k` is `particles[k]`)
/// and the index of its topology.
#[derive(Clone, Debug, PartialEq)]
struct Hull {
    particles: Vec<u32>,
    topology: u32,
    bound_radius: f64,
}

/// A static collider the hulls meet as a shape: a box as a polytope of
/// fixed corners, a sphere as its centre.
#[derive(Clone, Debug, PartialEq)]
enum Fixed {
    Box {
        vertices: Vec<DVec3>,
        normals: Vec<DVec3>,
        centres: Vec<DVec3>,
        centre: DVec3,
        bound: (DVec3, DVec3),
        material: Material,
    },
    Sphere {
        centre: DVec3,
        radius: f64,
        material: Material,
    },
    Plane {
        point: DVec3,
        normal: DVec3,
        material: Material,
    },
    Capsule {
        a: DVec3,
        b: DVec3,
        radius: f64,
        material: Material,
    },
}

/// One substep's frames: every hull's vertices and face planes, flat.
#[derive(Debug, Default)]
struct Frames {
    vertices: Vec<DVec3>,
    normals: Vec<DVec3>,
    centres: Vec<DVec3>,
    /// Per hull: start of its vertices, start of its faces.
    starts: Vec<(u32, u32)>,
    centre: Vec<DVec3>,
    /// Per hull: the largest displacement of its particles this substep.
    motion: Vec<f64>,
}

/// The hulls of a world and the static shapes they meet.
#[derive(Debug, Default)]
pub(crate) struct Hulls {
    hulls: Vec<Hull>,
    topologies: Vec<Topology>,
    /// The box topology of static boxes.
    box_topology: Option<Topology>,
    fixed: Vec<Fixed>,
    /// Per particle, the hull it belongs to (`u32::MAX`: none).
    pub(crate) owner: Vec<u32>,
    frames: Frames,
    /// Per hull, its index among this substep's rigid bodies of the contact
    /// set (`LOOSE` when it has an immovable particle).
    rigid: Vec<u32>,
    /// Every body's capsule limbs (particle pairs).
    limbs: Vec<[u32; 2]>,
    grid: SpatialHash,
}

/// The faces of a box whose corner `c` is at `(±x, ±y, ±z)` by the bits of `c`.
pub(crate) fn box_faces() -> Vec<Face> {
    vec![
        Face::quad(0, 4, 6, 2),
        Face::quad(1, 3, 7, 5),
        Face::quad(0, 1, 5, 4),
        Face::quad(2, 6, 7, 3),
        Face::quad(0, 2, 3, 1),
        Face::quad(4, 5, 7, 6),
    ]
}

/// The corners of a box in the order of [`box_faces`].
pub(crate) fn box_corners(centre: DVec3, rotation: glam::DQuat, half: DVec3) -> Vec<DVec3> {
    (0..8)
        .map(|c| {
            let corner = DVec3::new(
                if c & 1 == 0 { -1.0 } else { 1.0 },
                if c & 2 == 0 { -1.0 } else { 1.0 },
                if c & 4 == 0 { -1.0 } else { 1.0 },
            );
            centre + rotation * (corner * half)
        })
        .collect()
}

/// What the search needs of the world besides the particles.
pub(crate) struct Search<'a> {
    /// Particles with a radius not in a hull: tested against hulls.
    pub spheres: &'a [u32],
    pub materials: &'a dyn Fn(usize) -> Material,
    pub margin: f64,
    pub up: DVec3,
    pub stack_mass_scaling: f64,
    pub same_group: &'a dyn Fn(u32, u32) -> bool,
    pub h: f64,
    /// Below this tangential speed (m/s) a new contact sticks.
    pub sticking: f64,
    /// Whether contacts of the same features keep their points from one
    /// substep to the next ([`BodyContactSet::begin`]).
    pub persist: bool,
}

/// A ball meeting a hull: its centre at the start of the substep and its
/// radius, the side its centre is on (a sphere's particle, a point of a
/// limb; none for static geometry, whose centre `offset` then carries), and
/// what the contact takes from the pair.
struct Ball {
    side: Side,
    centre: DVec3,
    radius: f64,
    offset: DVec3,
    material: Material,
    weight_scale: [f64; 2],
    feature: FeatureId,
}

/// The kinds of contact besides the polytope manifolds' (whose kinds are
/// [`polytope::feature`]'s), the top byte of [`FeatureId::features`].
mod kind {
    pub const SPHERE: u64 = 0x10;
    pub const BALL: u64 = 0x11;
    pub const PLANE: u64 = 0x12;
    pub const LIMBS: u64 = 0x13;
    pub const LIMB_HULL: u64 = 0x14;
}

impl Hulls {
    /// Rebuilds the hulls from the world's rigid bodies and the static
    /// shapes they meet from `colliders`.
    pub(crate) fn build(
        &mut self,
        bodies: &BodySet,
        particle_count: usize,
        colliders: &[(Shape, Material)],
    ) {
        self.owner = vec![u32::MAX; particle_count];
        self.hulls.clear();
        self.topologies.clear();
        self.limbs = bodies.bodies.iter().flat_map(|b| b.limbs.clone()).collect();
        for id in bodies.rigid_ids() {
            let Some(body) = bodies.get(id) else { continue };
            let Some(rigid) = &body.rigid else { continue };
            let Some(topology) = Topology::from_faces(&rigid.rest, &rigid.faces) else {
                continue;
            };
            let index = match self.topologies.iter().position(|t| *t == topology) {
                Some(k) => k,
                None => {
                    self.topologies.push(topology);
                    self.topologies.len() - 1
                }
            };
            let hull = self.hulls.len() as u32;
            for &p in &body.particles {
                self.owner[p as usize] = hull;
            }
            self.hulls.push(Hull {
                particles: body.particles.clone(),
                topology: index as u32,
                bound_radius: rigid.bound_radius,
            });
        }
        let unit = box_corners(DVec3::ZERO, glam::DQuat::IDENTITY, DVec3::ONE);
        self.box_topology = Topology::from_faces(&unit, &box_faces());
        self.fixed.clear();
        for &(shape, material) in colliders {
            match shape {
                Shape::Box {
                    center,
                    rotation,
                    half_extents,
                } => {
                    let Some(topology) = &self.box_topology else {
                        continue;
                    };
                    let vertices = box_corners(center, rotation, half_extents);
                    let (mut normals, mut centres) = (Vec::new(), Vec::new());
                    let centre =
                        polytope::face_planes(topology, &vertices, &mut normals, &mut centres);
                    let bound = shape.bounds().unwrap_or((center, center));
                    self.fixed.push(Fixed::Box {
                        vertices,
                        normals,
                        centres,
                        centre,
                        bound,
                        material,
                    });
                }
                Shape::Sphere { center, radius } => self.fixed.push(Fixed::Sphere {
                    centre: center,
                    radius,
                    material,
                }),
                Shape::HalfSpace { point, normal } => self.fixed.push(Fixed::Plane {
                    point,
                    normal,
                    material,
                }),
                Shape::Capsule { a, b, radius } => self.fixed.push(Fixed::Capsule {
                    a,
                    b,
                    radius,
                    material,
                }),
            }
        }
    }

    pub(crate) fn is_empty(&self) -> bool {
        self.hulls.is_empty() && self.limbs.is_empty()
    }

    /// Whether particle `p` belongs to a hull.
    pub(crate) fn owns(&self, p: usize) -> bool {
        self.owner.get(p).is_some_and(|&h| h != u32::MAX)
    }

    /// Every hull's frame at the start of the substep.
    fn fill_frames(&mut self, particles: &Particles) {
        let frames = &mut self.frames;
        frames.vertices.clear();
        frames.normals.clear();
        frames.centres.clear();
        frames.starts.clear();
        frames.centre.clear();
        frames.motion.clear();
        for hull in &self.hulls {
            let start = (frames.vertices.len() as u32, frames.normals.len() as u32);
            frames.starts.push(start);
            let mut motion = 0.0f64;
            for &p in &hull.particles {
                let p = p as usize;
                frames.vertices.push(particles.previous[p]);
                motion = motion.max((particles.position[p] - particles.previous[p]).length());
            }
            frames.motion.push(motion);
            let vertices = &frames.vertices[start.0 as usize..];
            let centre = polytope::face_planes(
                &self.topologies[hull.topology as usize],
                vertices,
                &mut frames.normals,
                &mut frames.centres,
            );
            frames.centre.push(centre);
        }
    }

    fn frame(&self, hull: usize) -> Frame<'_> {
        let f = &self.frames;
        let (v, n) = f.starts[hull];
        let topology = &self.topologies[self.hulls[hull].topology as usize];
        let (v, n) = (v as usize, n as usize);
        Frame {
            topology,
            vertices: &f.vertices[v..v + self.hulls[hull].particles.len()],
            normals: &f.normals[n..n + topology.face_count()],
            centres: &f.centres[n..n + topology.face_count()],
            centre: f.centre[hull],
        }
    }

    /// This substep's body contacts.
    pub(crate) fn detect(
        &mut self,
        particles: &Particles,
        contacts: &mut BodyContactSet,
        search: &Search<'_>,
    ) {
        let mut found = contacts.clear();
        if self.is_empty() {
            contacts.begin(
                found,
                particles,
                (search.h, search.sticking),
                search.persist,
            );
            return;
        }
        self.fill_frames(particles);
        self.rigid.clear();
        for hull in &self.hulls {
            self.rigid
                .push(contacts.add_body(&hull.particles, particles));
        }
        let free: Vec<u32> = search
            .spheres
            .iter()
            .copied()
            .filter(|&s| !self.owns(s as usize))
            .collect();
        // Broad phase entries: hulls, then free spheres; each a centre and a
        // radius grown by its motion this substep.
        let mut centres = Vec::with_capacity(self.hulls.len() + free.len());
        let mut radii = Vec::with_capacity(centres.capacity());
        for (k, hull) in self.hulls.iter().enumerate() {
            centres.push(self.frames.centre[k]);
            radii.push(hull.bound_radius + self.frames.motion[k]);
        }
        for &s in &free {
            let s = s as usize;
            centres.push(particles.previous[s]);
            radii.push(
                particles.radius[s] + (particles.position[s] - particles.previous[s]).length(),
            );
        }
        let limbs_from = centres.len();
        for &[a, b] in &self.limbs {
            let (a, b) = (a as usize, b as usize);
            let (pa, pb) = (particles.previous[a], particles.previous[b]);
            let motion = (particles.position[a] - pa)
                .length()
                .max((particles.position[b] - pb).length());
            centres.push((pa + pb) * 0.5);
            radii.push(
                (pa - pb).length() * 0.5 + particles.radius[a].max(particles.radius[b]) + motion,
            );
        }
        let hull_count = self.hulls.len();
        let largest = radii.iter().copied().fold(0.0, f64::max);
        let entries: Vec<u32> = (0..centres.len() as u32).collect();
        let mut grid = std::mem::take(&mut self.grid);
        grid.build(
            &centres,
            &entries,
            2.0 * largest * (1.0 + search.margin) + 1.0e-6,
        );
        // Two free spheres meet nothing here (their contacts are the
        // sphere contacts'): only the hulls' and limbs' neighbourhoods count.
        let marked = |e: u32| (e as usize) < hull_count || (e as usize) >= limbs_from;
        grid.for_each_pair_marked(marked, |[a, b], _| {
            let (a, b) = (a as usize, b as usize);
            if (centres[a] - centres[b]).length() > (radii[a] + radii[b]) * (1.0 + search.margin) {
                return;
            }
            match (a < hull_count, b < hull_count) {
                (true, true) => self.hull_pair(particles, a, b, search, &mut found),
                (true, false) if b >= limbs_from => {
                    let limb = (self.limbs[b - limbs_from], (b - limbs_from) as u32);
                    self.limb_hull(particles, limb, a, search, &mut found)
                }
                (false, true) if a >= limbs_from => {
                    let limb = (self.limbs[a - limbs_from], (a - limbs_from) as u32);
                    self.limb_hull(particles, limb, b, search, &mut found)
                }
                (true, false) => {
                    self.sphere_hull(particles, free[b - hull_count], a, search, &mut found)
                }
                (false, true) => {
                    self.sphere_hull(particles, free[a - hull_count], b, search, &mut found)
                }
                (false, false) if a >= limbs_from && b >= limbs_from => {
                    let limbs = [self.limbs[a - limbs_from], self.limbs[b - limbs_from]];
                    let pair = [(a - limbs_from) as u32, (b - limbs_from) as u32];
                    limb_pair(particles, limbs, pair, search, &mut found);
                }
                (false, false) => {}
            }
        });
        self.grid = grid;
        for hull in 0..hull_count {
            self.hull_fixed(particles, hull, search, &mut found);
        }
        contacts.begin(
            found,
            particles,
            (search.h, search.sticking),
            search.persist,
        );
    }

    /// Stack mass scaling between bodies centred at `upper` and `lower`.
    fn scale(search: &Search<'_>, upper: DVec3, lower: DVec3) -> [f64; 2] {
        if search.stack_mass_scaling > 0.0 {
            let rise = (upper - lower).dot(search.up) * 0.5 * search.stack_mass_scaling;
            [rise.exp(), (-rise).exp()]
        } else {
            [1.0, 1.0]
        }
    }

    fn movable(&self, particles: &Particles, hull: usize) -> bool {
        self.hulls[hull]
            .particles
            .iter()
            .any(|&p| particles.inv_mass[p as usize] > 0.0)
    }

    /// The slop a contact may be found within: a small fraction of the
    /// smaller body.
    fn slop(search: &Search<'_>, size: f64) -> f64 {
        search.margin * 0.05 * size
    }

    fn side(&self, hull: usize, weights: &Weights) -> Side {
        let particles = &self.hulls[hull].particles;
        let mut side = Side {
            count: weights.count,
            body: self.rigid[hull],
            ..Side::default()
        };
        for k in 0..weights.count as usize {
            side.particles[k] = particles[weights.vertex[k] as usize];
            side.weights[k] = weights.weight[k];
        }
        side
    }

    fn hull_pair(
        &self,
        particles: &Particles,
        a: usize,
        b: usize,
        search: &Search<'_>,
        found: &mut Vec<BodyContact>,
    ) {
        if !self.movable(particles, a) && !self.movable(particles, b) {
            return;
        }
        let (first_a, first_b) = (self.hulls[a].particles[0], self.hulls[b].particles[0]);
        if (search.same_group)(first_a, first_b) {
            return;
        }
        let size = self.hulls[a].bound_radius.min(self.hulls[b].bound_radius);
        let reach = Self::slop(search, size) + self.frames.motion[a] + self.frames.motion[b];
        let (fa, fb) = (self.frame(a), self.frame(b));
        let Some(manifold) = polytope::manifold(&fa, &fb, reach, 0.01 * size) else {
            return;
        };
        let material =
            (search.materials)(first_a as usize).combine(&(search.materials)(first_b as usize));
        let (lower, upper) = if manifold.first_is_lower {
            (a, b)
        } else {
            (b, a)
        };
        let weight_scale =
            Self::scale(search, self.frames.centre[upper], self.frames.centre[lower]);
        self.push_manifold(
            &manifold,
            (STABILIZE * size, [first_a, first_b]),
            found,
            |point| {
                (
                    self.side(upper, &point.upper),
                    self.side(lower, &point.lower),
                    DVec3::ZERO,
                    material,
                    weight_scale,
                )
            },
        );
    }

    /// Pushes the manifold's points as contacts between the bodies `pair`
    /// ([`FeatureId::pair`]), their sides made by `sides` (upper side, lower
    /// side, offset, material, weight scale).
    fn push_manifold(
        &self,
        manifold: &Manifold,
        (slop, pair): (f64, [u32; 2]),
        found: &mut Vec<BodyContact>,
        sides: impl Fn(&polytope::ManifoldPoint) -> (Side, Side, DVec3, Material, [f64; 2]),
    ) {
        let first = found.len();
        for point in manifold.points.iter().flatten() {
            let (a, b, offset, material, weight_scale) = sides(point);
            let contact = BodyContact {
                a,
                b,
                normal: manifold.normal,
                offset,
                gap: 0.0,
                material,
                weight_scale,
                slop,
                feature: FeatureId {
                    pair,
                    features: point.feature,
                },
                ..BodyContact::unsolved()
            };
            found.push(contact);
        }
        close_patch(found, first);
    }

    fn sphere_hull(
        &self,
        particles: &Particles,
        sphere: u32,
        hull: usize,
        search: &Search<'_>,
        found: &mut Vec<BodyContact>,
    ) {
        let s = sphere as usize;
        if particles.inv_mass[s] == 0.0 && !self.movable(particles, hull) {
            return;
        }
        if (search.same_group)(sphere, self.hulls[hull].particles[0]) {
            return;
        }
        let radius = particles.radius[s];
        let motion = (particles.position[s] - particles.previous[s]).length();
        let size = self.hulls[hull].bound_radius.min(radius.max(1e-6));
        let reach = Self::slop(search, size) + motion + self.frames.motion[hull];
        let first = self.hulls[hull].particles[0] as usize;
        let ball = Ball {
            side: Side::one(sphere),
            centre: particles.previous[s],
            radius,
            offset: DVec3::ZERO,
            material: (search.materials)(s).combine(&(search.materials)(first)),
            weight_scale: Self::scale(search, particles.previous[s], self.frames.centre[hull]),
            feature: FeatureId {
                pair: [sphere, first as u32],
                features: kind::SPHERE << 56,
            },
        };
        let frame = self.frame(hull);
        found.extend(self.ball_contact(&frame, hull, ball, (reach, STABILIZE * size)));
    }

    /// A capsule limb `(particles, index)` against a hull: balls of the
    /// limb's radius where it is (linear between its particles') at the
    /// axis points of [`capsule_points`], each the hull's nearest point to
    /// it, so a limb lying across a box's edge rests on the edge, not only
    /// where its end particles' spheres reach. The ends are those spheres'
    /// (they meet hulls as free spheres), so only inner points are added.
    fn limb_hull(
        &self,
        particles: &Particles,
        ([p, q], index): ([u32; 2], u32),
        hull: usize,
        search: &Search<'_>,
        found: &mut Vec<BodyContact>,
    ) {
        let first = self.hulls[hull].particles[0];
        let (pu, qu) = (p as usize, q as usize);
        if (search.same_group)(p, first)
            || (particles.inv_mass[pu] == 0.0
                && particles.inv_mass[qu] == 0.0
                && !self.movable(particles, hull))
        {
            return;
        }
        let frame = self.frame(hull);
        let (a, b) = (particles.previous[pu], particles.previous[qu]);
        let (ra, rb) = (particles.radius[pu], particles.radius[qu]);
        let motion = (particles.position[pu] - a)
            .length()
            .max((particles.position[qu] - b).length());
        let size = self.hulls[hull].bound_radius.min(ra.min(rb).max(1e-6));
        let reach = Self::slop(search, size) + motion + self.frames.motion[hull];
        let material = (search.materials)(pu).combine(&(search.materials)(first as usize));
        let patch = found.len();
        for (k, (t, centre)) in capsule_points(&frame, a, b).into_iter().enumerate() {
            if t <= 1e-9 || t >= 1.0 - 1e-9 {
                continue;
            }
            let ball = Ball {
                side: Side {
                    particles: [p, q, 0],
                    weights: [1.0 - t, t, 0.0],
                    count: 2,
                    body: LOOSE,
                },
                centre,
                radius: ra + (rb - ra) * t,
                offset: DVec3::ZERO,
                material,
                weight_scale: Self::scale(search, centre, self.frames.centre[hull]),
                feature: FeatureId {
                    pair: [index, first],
                    features: kind::LIMB_HULL << 56 | k as u64,
                },
            };
            found.extend(self.ball_contact(&frame, hull, ball, (reach, STABILIZE * size)));
        }
        close_patch(found, patch);
    }

    /// A hull against a static ball `(centre, radius, material)`: one
    /// contact at the hull's point nearest the centre, when within reach.
    fn ball_hull(
        &self,
        frame: &Frame<'_>,
        hull: usize,
        (centre, radius, material): (DVec3, f64, Material),
        feature: FeatureId,
        search: &Search<'_>,
        found: &mut Vec<BodyContact>,
    ) {
        let size = self.hulls[hull].bound_radius;
        let reach = Self::slop(search, size) + self.frames.motion[hull];
        let ball = Ball {
            side: Side::default(),
            centre,
            radius,
            offset: centre,
            material,
            weight_scale: [1.0, 1.0],
            feature,
        };
        found.extend(self.ball_contact(frame, hull, ball, (reach, STABILIZE * size)));
    }

    /// The contact of `ball` with the hull's point nearest its centre, when
    /// they are within `reach`; `slop` is [`BodyContact::slop`].
    fn ball_contact(
        &self,
        frame: &Frame<'_>,
        hull: usize,
        ball: Ball,
        (reach, slop): (f64, f64),
    ) -> Option<BodyContact> {
        let (weights, _, normal, distance) = polytope::closest_to_point(frame, ball.centre);
        (distance - ball.radius < reach).then(|| BodyContact {
            a: ball.side,
            b: self.side(hull, &weights),
            normal,
            offset: ball.offset,
            gap: ball.radius,
            material: ball.material,
            weight_scale: ball.weight_scale,
            slop,
            feature: ball.feature,
            ..BodyContact::unsolved()
        })
    }

    /// A hull against the static boxes, spheres, planes and capsules.
    fn hull_fixed(
        &self,
        particles: &Particles,
        hull: usize,
        search: &Search<'_>,
        found: &mut Vec<BodyContact>,
    ) {
        if self.fixed.is_empty() || !self.movable(particles, hull) {
            return;
        }
        let frame = self.frame(hull);
        let grown = self.hulls[hull].bound_radius + self.frames.motion[hull];
        let size = self.hulls[hull].bound_radius;
        let reach = Self::slop(search, size) + self.frames.motion[hull];
        let first = self.hulls[hull].particles[0] as usize;
        for (j, fixed) in self.fixed.iter().enumerate() {
            let pair = [first as u32, FeatureId::STATIC | j as u32];
            let on = |kind: u64, k: usize| FeatureId {
                pair,
                features: kind << 56 | k as u64,
            };
            match fixed {
                Fixed::Box {
                    vertices,
                    normals,
                    centres,
                    centre,
                    bound,
                    material,
                } => {
                    let (lo, hi) = *bound;
                    let c = frame.centre;
                    if (c - (lo - grown)).min_element() < 0.0
                        || ((hi + grown) - c).min_element() < 0.0
                    {
                        continue;
                    }
                    let Some(topology) = &self.box_topology else {
                        continue;
                    };
                    let fixed_frame = Frame {
                        topology,
                        vertices,
                        normals,
                        centres,
                        centre: *centre,
                    };
                    let Some(manifold) =
                        polytope::manifold(&frame, &fixed_frame, reach, 0.01 * size)
                    else {
                        continue;
                    };
                    let material = material.combine(&(search.materials)(first));
                    let at = |w: &Weights| {
                        (0..w.count as usize).fold(DVec3::ZERO, |acc, k| {
                            acc + vertices[w.vertex[k] as usize] * w.weight[k]
                        })
                    };
                    self.push_manifold(&manifold, (STABILIZE * size, pair), found, |point| {
                        if manifold.first_is_lower {
                            // The hull is below: the box's points are the fixed upper side.
                            (
                                Side::default(),
                                self.side(hull, &point.lower),
                                at(&point.upper),
                                material,
                                [1.0, 1.0],
                            )
                        } else {
                            (
                                self.side(hull, &point.upper),
                                Side::default(),
                                -at(&point.lower),
                                material,
                                [1.0, 1.0],
                            )
                        }
                    });
                }
                Fixed::Sphere {
                    centre,
                    radius,
                    material,
                } => {
                    if (frame.centre - *centre).length() > grown + radius + reach {
                        continue;
                    }
                    let material = material.combine(&(search.materials)(first));
                    let ball = (*centre, *radius, material);
                    self.ball_hull(&frame, hull, ball, on(kind::BALL, 0), search, found);
                }
                Fixed::Capsule {
                    a,
                    b,
                    radius,
                    material,
                } => {
                    let axis = closest_on_segment(*a, *b, frame.centre);
                    if (frame.centre - axis).length() > grown + radius + reach {
                        continue;
                    }
                    let material = material.combine(&(search.materials)(first));
                    let patch = found.len();
                    for (k, (_, centre)) in capsule_points(&frame, *a, *b).into_iter().enumerate() {
                        let ball = (centre, *radius, material);
                        self.ball_hull(&frame, hull, ball, on(kind::BALL, k), search, found);
                    }
                    close_patch(found, patch);
                }
                Fixed::Plane {
                    point,
                    normal,
                    material,
                } => {
                    let material = material.combine(&(search.materials)(first));
                    let patch = found.len();
                    for (k, v) in frame.vertices.iter().enumerate() {
                        if (*v - *point).dot(*normal) >= reach {
                            continue;
                        }
                        let weights = Weights {
                            vertex: [k as u16, 0, 0],
                            weight: [1.0, 0.0, 0.0],
                            count: 1,
                        };
                        let contact = BodyContact {
                            a: self.side(hull, &weights),
                            b: Side::default(),
                            normal: *normal,
                            offset: -*point,
                            gap: 0.0,
                            material,
                            weight_scale: [1.0, 1.0],
                            slop: STABILIZE * size,
                            feature: on(kind::PLANE, k),
                            ..BodyContact::unsolved()
                        };
                        found.push(contact);
                    }
                    close_patch(found, patch);
                }
            }
        }
    }
}

/// Points spread over the stretch of a capsule's axis that a hull spans.
const CAPSULE_SPAN_POINTS: usize = 5;

/// Where a capsule's axis `a`–`b` meets a hull as balls, each as its
/// parameter on the axis and its point: the axis point nearest the hull
/// (alternating nearest points, which converge for two convex sets while
/// they are apart), and points spread over the stretch of axis the hull
/// spans, so a hull lying along a capsule rests on a line of support, and
/// one that has sunk into it (where the alternation finds a point inside,
/// not the deepest) is pushed out along that line.
fn capsule_points(frame: &Frame<'_>, a: DVec3, b: DVec3) -> Vec<(f64, DVec3)> {
    let mut nearest = closest_on_segment(a, b, frame.centre);
    for _ in 0..4 {
        let (_, on_hull, _, _) = polytope::closest_to_point(frame, nearest);
        nearest = closest_on_segment(a, b, on_hull);
    }
    let axis = b - a;
    let length = axis.length_squared();
    let along = |v: &DVec3| (*v - a).dot(axis) / length;
    if length <= 0.0 {
        return vec![(0.0, nearest)];
    }
    let mut points = vec![(along(&nearest).clamp(0.0, 1.0), nearest)];
    let (lo, hi) = frame
        .vertices
        .iter()
        .map(along)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), t| {
            (lo.min(t), hi.max(t))
        });
    let (lo, hi) = (lo.clamp(0.0, 1.0), hi.clamp(0.0, 1.0));
    for k in 0..CAPSULE_SPAN_POINTS {
        let t = lo + (hi - lo) * k as f64 / (CAPSULE_SPAN_POINTS - 1) as f64;
        let p = a + axis * t;
        if (p - nearest).length() > 1e-9 {
            points.push((t, p));
        }
    }
    points
}

/// Marks `found[first..]` as the contacts of one manifold.
fn close_patch(found: &mut [BodyContact], first: usize) {
    let count = (found.len() - first) as u32;
    for c in &mut found[first..] {
        c.patch = [first as u32, count];
    }
}

/// Two capsule limbs (each the union of balls on its axis, the radius linear
/// between its particles'): a contact where they reach deepest into each
/// other when that is inside both axes (the crossing), and where an end of one
/// reaches deepest at an inner point of the other (limbs lying side by side). Where both nearest points
/// are ends, the ends' particle spheres already meet, so nothing is added.
/// Limbs that share a particle (joined) or whose particles share a
/// collision group do not meet.
fn limb_pair(
    particles: &Particles,
    [la, lb]: [[u32; 2]; 2],
    pair: [u32; 2],
    search: &Search<'_>,
    found: &mut Vec<BodyContact>,
) {
    if la.iter().any(|p| lb.contains(p))
        || la
            .iter()
            .any(|&p| lb.iter().any(|&q| (search.same_group)(p, q)))
        || la
            .iter()
            .chain(&lb)
            .all(|&p| particles.inv_mass[p as usize] == 0.0)
    {
        return;
    }
    let at = |l: [u32; 2]| {
        let (p, r) = (&particles.previous, &particles.radius);
        let (a, b) = (l[0] as usize, l[1] as usize);
        (p[a], p[b], r[b] - r[a])
    };
    let ((a0, a1, ka), (b0, b1, kb)) = (at(la), at(lb));
    let inner = |u: f64| u > 1e-9 && u < 1.0 - 1e-9;
    let (mut s, mut t) = polytope::closest_on_segments(a0, a1, b0, b1);
    // The overlap `r_a(s) + r_b(t) - |x_a(s) - x_b(t)|` is concave in
    // `(s, t)`: ascending one parameter at a time from the axes' nearest
    // points reaches its deepest point, which a taper moves toward the thick end.
    for _ in 0..4 {
        s = deepest_parameter(a0, a1, ka, b0.lerp(b1, t));
        t = deepest_parameter(b0, b1, kb, a0.lerp(a1, s));
    }
    if inner(s) && inner(t) {
        let feature = limb_feature(pair, 0);
        limb_contact(particles, [la, lb], [s, t], feature, search, found);
    }
    for (k, (end, u)) in [(a0, 0.0), (a1, 1.0)].into_iter().enumerate() {
        let t = deepest_parameter(b0, b1, kb, end);
        if inner(t) {
            let feature = limb_feature(pair, 1 + k);
            limb_contact(particles, [la, lb], [u, t], feature, search, found);
        }
    }
    for (k, (end, u)) in [(b0, 0.0), (b1, 1.0)].into_iter().enumerate() {
        let s = deepest_parameter(a0, a1, ka, end);
        if inner(s) {
            let feature = limb_feature(pair, 3 + k);
            limb_contact(particles, [la, lb], [s, u], feature, search, found);
        }
    }
}

/// The feature of a limb contact: the two limbs' indices and which point
/// (the crossing, or an end of either).
fn limb_feature(pair: [u32; 2], point: usize) -> FeatureId {
    FeatureId {
        pair,
        features: kind::LIMBS << 56 | point as u64,
    }
}

/// The parameter `s` in `[0, 1]` where a ball on segment `a b`, its radius
/// growing by `slope` from `a` to `b`, reaches deepest past point `y`: the
/// maximum of `slope s - |a + s (b - a) - y|` (closed form; the nearest
/// point when `slope` is zero).
fn deepest_parameter(a: DVec3, b: DVec3, slope: f64, y: DVec3) -> f64 {
    let d = b - a;
    let length_squared = d.length_squared();
    if length_squared <= 1e-300 {
        return 0.0;
    }
    let nearest = (y - a).dot(d) / length_squared;
    let length = length_squared.sqrt();
    if slope.abs() >= length {
        return if slope > 0.0 { 1.0 } else { 0.0 };
    }
    let off_axis = (a + d * nearest - y).length();
    (nearest + slope * off_axis / (length * (length_squared - slope * slope).sqrt()))
        .clamp(0.0, 1.0)
}

/// The contact between limb `la` at parameter `s` and limb `lb` at `t`,
/// kept when the two capsules could meet by the end of the substep.
fn limb_contact(
    particles: &Particles,
    [la, lb]: [[u32; 2]; 2],
    [s, t]: [f64; 2],
    feature: FeatureId,
    search: &Search<'_>,
    found: &mut Vec<BodyContact>,
) {
    let side = |l: [u32; 2], u: f64| Side {
        particles: [l[0], l[1], 0],
        weights: [1.0 - u, u, 0.0],
        count: 2,
        body: LOOSE,
    };
    let (a, b) = (side(la, s), side(lb, t));
    let point = |side: &Side| {
        side.weighted()
            .fold(DVec3::ZERO, |acc, (p, w)| acc + particles.previous[p] * w)
    };
    let radius = |side: &Side| {
        side.weighted()
            .fold(0.0, |acc, (p, w)| acc + particles.radius[p] * w)
    };
    let (pa, pb) = (point(&a), point(&b));
    let (ra, rb) = (radius(&a), radius(&b));
    let delta = pa - pb;
    let distance = delta.length();
    let normal = if distance > 1e-12 {
        delta / distance
    } else {
        // Axes through one point: push apart across both.
        let across = (particles.previous[la[1] as usize] - particles.previous[la[0] as usize])
            .cross(particles.previous[lb[1] as usize] - particles.previous[lb[0] as usize]);
        crate::math::normalize_or(across, search.up)
    };
    let motion = |l: [u32; 2]| {
        l.iter()
            .map(|&p| (particles.position[p as usize] - particles.previous[p as usize]).length())
            .fold(0.0, f64::max)
    };
    let size = ra.min(rb).max(1e-6);
    let reach = Hulls::slop(search, size) + motion(la) + motion(lb);
    if distance - (ra + rb) >= reach {
        return;
    }
    let contact = BodyContact {
        a,
        b,
        normal,
        offset: DVec3::ZERO,
        gap: ra + rb,
        material: (search.materials)(la[0] as usize).combine(&(search.materials)(lb[0] as usize)),
        weight_scale: Hulls::scale(search, pa, pb),
        slop: STABILIZE * size,
        feature,
        ..BodyContact::unsolved()
    };
    found.push(contact);
}
