//! Waking on contact. The broad phase indexes awake particles only, so a
//! sleeper is never paired with anything; instead, before each substep's
//! contacts are made, every awake movable collider is looked up in an index of
//! the sleeping ones, and a sleeping island that anything awake would touch
//! (closer than the contact reach, `(r_a + r_b)(1 + margin)`, the test that
//! makes a contact) wakes before the contacts are made, so it takes part in
//! them. Colliders are spheres (particles with a radius) and rigid hulls, each
//! a hull as its bounding sphere: a wake test only, looser than a contact.
//!
//! The index is a grid over the sleepers, rebuilt only when the sleeping set
//! changes (sleepers do not move), so a substep costs one lookup per awake
//! collider near the sleepers' bounding box and nothing per sleeper.

use glam::DVec3;

use super::{NO_HULL, Sleep};
use crate::bodies::{BodyId, BodySet};
use crate::collision::grid::SpatialHash;
use crate::particles::Particles;

/// The sleeping colliders, indexed.
#[derive(Debug, Default)]
pub(super) struct WakeIndex {
    grid: SpatialHash,
    /// Per entry: a particle of the island it wakes, its centre and radius.
    owner: Vec<u32>,
    centre: Vec<DVec3>,
    radius: Vec<f64>,
    largest: f64,
    /// The entries' bounding box.
    bounds: (DVec3, DVec3),
    valid: bool,
}

impl WakeIndex {
    pub(super) fn invalidate(&mut self) {
        self.valid = false;
    }
}

/// A collider as the wake test sees it.
#[derive(Clone, Copy, Debug)]
struct Collider {
    /// A particle of it (its island is the collider's).
    owner: u32,
    centre: DVec3,
    radius: f64,
}

impl Sleep {
    /// Rigid hull `b` (a world body index) as one collider: its bounding
    /// sphere around the mean of its particles, widened by their radii.
    fn hull_collider(&self, particles: &Particles, bodies: &BodySet, b: u32) -> Option<Collider> {
        let body = bodies.get(BodyId(b))?;
        let rigid = body.rigid.as_ref()?;
        let &first = body.particles.first()?;
        let pos = &particles.position;
        let origin = pos[first as usize];
        let (mut sum, mut widest) = (DVec3::ZERO, 0.0f64);
        for &p in &body.particles {
            sum += pos[p as usize] - origin;
            widest = widest.max(particles.radius[p as usize]);
        }
        Some(Collider {
            owner: first,
            centre: origin + sum / body.particles.len() as f64,
            radius: rigid.bound_radius + widest,
        })
    }

    /// The collider particle `i` is part of: its hull, or itself.
    fn collider_of(&self, particles: &Particles, bodies: &BodySet, i: usize) -> Option<Collider> {
        match self.hull_of[i] {
            NO_HULL => Some(Collider {
                owner: i as u32,
                centre: particles.position[i],
                radius: particles.radius[i],
            }),
            b => self.hull_collider(particles, bodies, b),
        }
    }

    /// Calls `f` with every collider whose island is asleep (`asleep`) or
    /// awake and movable (`!asleep`): the spheres among `members` that are
    /// not corners of a hull, then the hulls.
    fn colliders(
        &self,
        particles: &Particles,
        bodies: &BodySet,
        members: &[u32],
        asleep: bool,
        mut f: impl FnMut(Collider),
    ) {
        let wanted = |i: usize| {
            self.is_asleep(i) == asleep && (asleep || self.weights.real(particles, i) > 0.0)
        };
        for &m in members {
            if self.hull_of[m as usize] == NO_HULL && wanted(m as usize) {
                f(Collider {
                    owner: m,
                    centre: particles.position[m as usize],
                    radius: particles.radius[m as usize],
                });
            }
        }
        for &b in &self.hulls {
            let Some(body) = bodies.get(BodyId(b)) else {
                continue;
            };
            if body.particles.iter().any(|&p| wanted(p as usize))
                && let Some(c) = self.hull_collider(particles, bodies, b)
            {
                f(c);
            }
        }
    }

    /// Indexes the sleeping colliders, when the sleeping set changed.
    fn index_sleepers(
        &mut self,
        particles: &Particles,
        bodies: &BodySet,
        members: &[u32],
        margin: f64,
    ) {
        if self.wake.valid {
            return;
        }
        let mut found = Vec::new();
        self.colliders(particles, bodies, members, true, |c| found.push(c));
        let index = &mut self.wake;
        index.owner.clear();
        index.centre.clear();
        index.radius.clear();
        let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
        for c in &found {
            index.owner.push(c.owner);
            index.centre.push(c.centre);
            index.radius.push(c.radius);
            lo = lo.min(c.centre);
            hi = hi.max(c.centre);
        }
        index.largest = index.radius.iter().copied().fold(0.0, f64::max);
        index.bounds = (lo, hi);
        let entries: Vec<u32> = (0..found.len() as u32).collect();
        let cell = 2.0 * index.largest * (1.0 + margin);
        index.grid.build(&index.centre, &entries, cell);
        index.valid = true;
    }

    /// Before a substep's contacts are made: wakes every sleeping island an
    /// awake movable collider would touch. `members` are the world's
    /// colliding particles.
    pub(crate) fn wake_touched(
        &mut self,
        particles: &mut Particles,
        bodies: &BodySet,
        members: &[u32],
        margin: f64,
    ) {
        if self.asleep == 0 {
            return;
        }
        self.index_sleepers(particles, bodies, members, margin);
        let mut awake = Vec::new();
        self.colliders(particles, bodies, members, false, |c| awake.push(c));
        self.wake_around(particles, members, &awake, margin);
    }

    /// Wakes every sleeping island within contact reach of particle `i`'s
    /// collider where it is now: for a particle moved by hand, which wakes
    /// what it was put against even when nothing moves it (an immovable one).
    pub(crate) fn wake_near(
        &mut self,
        particles: &mut Particles,
        bodies: &BodySet,
        members: &[u32],
        margin: f64,
        i: usize,
    ) {
        if self.asleep == 0 || self.hull_of.get(i).is_none() {
            return;
        }
        self.index_sleepers(particles, bodies, members, margin);
        if let Some(c) = self.collider_of(particles, bodies, i) {
            self.wake_around(particles, members, &[c], margin);
        }
    }

    /// Calls `join(a, b)` for the owners of every two awake colliders within
    /// contact reach of each other, one of them a hull: what the wake test
    /// would see, so an island that sleeps has nothing awake within its wake
    /// reach (a hull's bounding sphere reaches further than its contacts).
    /// Spheres among themselves are joined by their contacts already.
    pub(super) fn join_near_hulls(
        &self,
        particles: &Particles,
        bodies: &BodySet,
        members: &[u32],
        margin: f64,
        join: &mut dyn FnMut(u32, u32),
    ) {
        if self.hulls.is_empty() {
            return;
        }
        let mut found = Vec::new();
        self.colliders(particles, bodies, members, false, |c| found.push(c));
        let is_hull = |c: &Collider| self.hull_of[c.owner as usize] != NO_HULL;
        let centres: Vec<DVec3> = found.iter().map(|c| c.centre).collect();
        let largest = found.iter().map(|c| c.radius).fold(0.0, f64::max);
        let entries: Vec<u32> = (0..found.len() as u32).collect();
        let mut grid = SpatialHash::default();
        grid.build(&centres, &entries, 2.0 * largest * (1.0 + margin));
        grid.for_each_pair(|[a, b], _| {
            let (a, b) = (&found[a as usize], &found[b as usize]);
            let reach = (a.radius + b.radius) * (1.0 + margin);
            if (is_hull(a) || is_hull(b)) && a.centre.distance_squared(b.centre) < reach * reach {
                join(a.owner, b.owner);
            }
        });
    }

    /// Wakes every sleeping island within contact reach of `sources`.
    fn wake_around(
        &mut self,
        particles: &mut Particles,
        members: &[u32],
        sources: &[Collider],
        margin: f64,
    ) {
        let index = &self.wake;
        let (lo, hi) = index.bounds;
        let mut touched = Vec::new();
        for c in sources {
            let search = (c.radius + index.largest) * (1.0 + margin);
            if (c.centre - (lo - search)).min_element() < 0.0
                || ((hi + search) - c.centre).min_element() < 0.0
            {
                continue;
            }
            index.grid.for_each_near(c.centre, search, |e| {
                let e = e as usize;
                let reach = (c.radius + index.radius[e]) * (1.0 + margin);
                if c.centre.distance_squared(index.centre[e]) < reach * reach {
                    touched.push(self.island_of[index.owner[e] as usize]);
                }
            });
        }
        touched.retain(|&k| k != super::AWAKE);
        if touched.is_empty() {
            return;
        }
        touched.sort_unstable();
        touched.dedup();
        for k in touched {
            self.wake_island(particles, k);
        }
        self.refresh(particles, members);
    }
}
