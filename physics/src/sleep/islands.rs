//! Finding the islands that may sleep: union-find over the awake movable
//! particles, joined by every coupling the constraint sets (contacts among
//! them) and the springs report, and by the wake test's own reach around
//! rigid hulls (`wake.rs`), so nothing awake is within an asleep island's
//! wake reach. Rebuilt from scratch when it runs: O(particles + couplings)
//! and a grid of the hulls, about a tenth of a 1,000-player crowd's step.
//! So it runs when some particle has just rested long enough, and, while
//! others have rested that long already, every [`ISLAND_PERIOD`] steps. A
//! player standing still among moving ones keeps its island awake; an
//! island comes to rest without a newly rested particle only when a
//! coupling that tied it to a moving one ends (a contact, a removed
//! constraint), and then sleeps at most that many steps late.

use super::{AWAKE, Sleep};
use crate::bodies::BodySet;
use crate::constraints::ConstraintStore;
use crate::particles::Particles;
use crate::springs::SpringSet;

/// Steps after which islands are looked for again while some particles
/// have rested long enough and none has newly done so.
pub(crate) const ISLAND_PERIOD: u32 = 8;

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
    /// then, when islands are due to be looked for (the module doc), puts
    /// to sleep each island whose particles have all rested
    /// [`super::SleepSettings::time`].
    pub(crate) fn settle(&mut self, particles: &mut Particles, world: &WorldParts<'_>, dt: f64) {
        if !self.settings.enabled {
            return;
        }
        let rested = self.update_rest(particles, dt);
        self.since_islands = self.since_islands.saturating_add(1);
        if rested.candidates == 0 || !(rested.new || self.since_islands >= ISLAND_PERIOD) {
            return;
        }
        self.since_islands = 0;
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
