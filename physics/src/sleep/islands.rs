//! Finding the islands that may sleep: union-find over the awake movable
//! particles, joined by every coupling the constraint sets (contacts among
//! them) and the springs report, and by the wake test's own reach around
//! rigid hulls (`wake.rs`), so nothing awake is within an asleep island's
//! wake reach. Rebuilt from scratch when it runs, which is only at the end of
//! a step in which some particle has rested long enough: O(particles +
//! couplings), a small part of the step that made the contacts.

use super::{AWAKE, Sleep};
use crate::bodies::BodySet;
use crate::constraints::ConstraintStore;
use crate::particles::Particles;
use crate::springs::SpringSet;

/// What of the world island finding reads.
pub(crate) struct WorldParts<'a> {
    pub constraints: &'a ConstraintStore,
    pub springs: Option<&'a SpringSet>,
    pub bodies: &'a BodySet,
    /// The colliding particles, and the collision margin.
    pub members: &'a [u32],
    pub margin: f64,
}

/// The lowest particle of `i`'s component (path halving).
fn root(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let up = parent[parent[i as usize] as usize];
        parent[i as usize] = up;
        i = up;
    }
    i
}

impl Sleep {
    /// At the end of a step of `dt`: updates every awake particle's rest,
    /// then puts to sleep each island whose particles have all rested
    /// [`super::SleepSettings::time`].
    pub(crate) fn settle(&mut self, particles: &mut Particles, world: &WorldParts<'_>, dt: f64) {
        if !self.settings.enabled || self.update_rest(particles, dt) == 0 {
            return;
        }
        for island in self.resting_islands(particles, world) {
            self.put_to_sleep(particles, island);
        }
    }

    /// The awake islands whose every particle has rested long enough, each in
    /// particle order, listed by their lowest particle.
    fn resting_islands(&self, particles: &Particles, world: &WorldParts<'_>) -> Vec<Vec<u32>> {
        let n = particles.len();
        let joins =
            |i: u32| self.island_of[i as usize] == AWAKE && particles.inv_mass[i as usize] > 0.0;
        let mut parent: Vec<u32> = (0..n as u32).collect();
        let mut join = |a: u32, b: u32| {
            if !(joins(a) && joins(b)) {
                return;
            }
            let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
            parent[ra.max(rb) as usize] = ra.min(rb);
        };
        for set in world.constraints.sets() {
            set.couple(&mut join);
        }
        if let Some(springs) = world.springs {
            springs.springs.iter().for_each(|s| join(s.a, s.b));
        }
        self.join_near_hulls(
            particles,
            world.bodies,
            world.members,
            world.margin,
            &mut join,
        );
        // An island rests when all of its particles do.
        let time = self.settings.time;
        let mut resting = vec![true; n];
        for i in (0..n as u32).filter(|&i| joins(i)) {
            let r = root(&mut parent, i) as usize;
            resting[r] &= self.rest[i as usize] >= time;
        }
        let mut slot = vec![u32::MAX; n];
        let mut islands: Vec<Vec<u32>> = Vec::new();
        for i in (0..n as u32).filter(|&i| joins(i)) {
            let r = root(&mut parent, i) as usize;
            if !resting[r] {
                continue;
            }
            if slot[r] == u32::MAX {
                slot[r] = islands.len() as u32;
                islands.push(Vec::new());
            }
            islands[slot[r] as usize].push(i);
        }
        islands
    }
}
