//! The sphere–sphere broad phase's candidate pairs, kept across substeps: a
//! Verlet neighbour list, as molecular dynamics keeps one (Verlet 1967).
//!
//! The grid ([`super::grid`]) is walked with its reach widened by a skin,
//! and the pairs it finds serve every later substep until some member has
//! moved half the skin from where it stood at the walk. Two members further
//! apart than reach + skin at the walk, each having moved at most half the
//! skin, are still further apart than the reach: no contact is missed, and
//! the narrow phase tests each candidate at its current positions as it
//! would a fresh walk's. Building the grid and walking it is most of the
//! broad phase's cost (a cell visit per neighbour cell per member per
//! substep), while a crowd, a pile or anything at rest moves half a skin in
//! many substeps. A few that move further (a thrown ball, a player shoved)
//! have their candidates looked up again each substep in the walk's grid
//! (the list is patched); past one member in [`MAX_ESCAPED_SHARE`] it is
//! walked afresh.
//!
//! The list is walked afresh when the members change (a particle added or
//! removed, islands falling asleep or waking: [`PairCache::forget`] and the
//! member comparison) or the largest radius does. Candidates come in the
//! walk's order and the entries keep the walk's cell order, so the contacts
//! are made in one order for one history, whatever the thread count.

use glam::DVec3;
use rayon::prelude::*;

use super::grid::SpatialHash;

/// From this many particles the broad phase's walk and the static
/// contacts' search (`detect.rs`) run in ranges of [`WALK_CHUNK`] on the
/// rayon pool, each range's finds kept apart and all of them then joined in
/// range order: the same results in the same order as one pass, for any
/// number of threads. Below it one pass stores them as it goes.
pub(crate) const PARALLEL_WALK_FROM: usize = 512;
pub(crate) const WALK_CHUNK: usize = 256;

/// The list is patched while at most one member in this many (or four)
/// moved half the skin since the walk, and walked afresh past that.
const MAX_ESCAPED_SHARE: usize = 32;

/// The skin, as a fraction of the largest radius: wider keeps the list for
/// more substeps and makes more candidates per walk and per test (the
/// candidates grow with the cube of the widened reach).
pub(crate) const SKIN: f64 = 0.5;

/// Candidate pairs of the last walk, and where the members stood then.
#[derive(Debug, Default)]
pub(crate) struct PairCache {
    valid: bool,
    /// The members walked, in member order.
    members: Vec<u32>,
    /// The reach the list was walked for, skin excluded.
    reach: f64,
    skin: f64,
    /// The walk's grid: each entry's particle, in cell order, and its
    /// position at the walk; the escaped are looked up in it.
    grid: SpatialHash,
    /// Candidates in walk order: particles `i < j` and their entries.
    pairs: Vec<([u32; 2], [u32; 2])>,
    /// The entries' positions this substep.
    positions: Vec<DVec3>,
    /// Entries that moved more than half the skin since the walk, and a
    /// flag per entry.
    escaped: Vec<u32>,
    is_escaped: Vec<bool>,
    /// With some escaped: the walk's candidates between the others, then
    /// the escaped ones' candidates found this substep.
    patched: Vec<([u32; 2], [u32; 2])>,
    /// Substeps served by a walk, by the list as walked, and by the list
    /// patched for escaped members (for measuring).
    pub(crate) walks: u64,
    pub(crate) reuses: u64,
    pub(crate) patches: u64,
}

/// What the members' motion since the walk leaves of the list.
enum Fit {
    Whole,
    /// Some moved half the skin: their pairs are found again.
    Patched,
    Stale,
}

impl PairCache {
    /// The next substep walks afresh (the world's particles or constraints
    /// changed).
    pub(crate) fn forget(&mut self) {
        self.valid = false;
    }

    /// Brings the list up to date for `members` at `positions` and a
    /// contact reach of `reach` (the grid's cell without skin): kept when the
    /// members and the reach are those of the last walk and none moved half
    /// the skin since; patched when a few did (their candidates looked up
    /// in the walk's grid); else walked afresh.
    pub(crate) fn update(&mut self, positions: &[DVec3], members: &[u32], reach: f64, skin: f64) {
        match self.fit(positions, members, reach, skin) {
            Fit::Whole => self.reuses += 1,
            Fit::Patched => {
                self.patch();
                self.patches += 1;
            }
            Fit::Stale => {
                self.walk(positions, members, reach, skin);
                self.walks += 1;
            }
        }
    }

    /// Gathers the entries' positions and the escaped entries, and says
    /// what is left of the list.
    fn fit(&mut self, positions: &[DVec3], members: &[u32], reach: f64, skin: f64) -> Fit {
        for &e in &self.escaped {
            self.is_escaped[e as usize] = false;
        }
        self.escaped.clear();
        if !self.valid || self.reach != reach || self.skin != skin || self.members != members {
            return Fit::Stale;
        }
        let limit = 0.25 * skin * skin;
        self.positions.clear();
        let walked = self.grid.entries().iter().zip(self.grid.entry_positions());
        for (e, (&particle, at)) in walked.enumerate() {
            let p = positions[particle as usize];
            if p.distance_squared(*at) > limit {
                self.escaped.push(e as u32);
                self.is_escaped[e] = true;
            }
            self.positions.push(p);
        }
        // Each escaped member costs a neighbourhood query a substep; past a
        // few a walk is cheaper.
        if self.escaped.is_empty() {
            Fit::Whole
        } else if self.escaped.len() <= (self.grid.entries().len() / MAX_ESCAPED_SHARE).max(4) {
            Fit::Patched
        } else {
            Fit::Stale
        }
    }

    /// The walk's candidates between members still within half the skin,
    /// then each escaped member's: a member within reach of it now is
    /// within reach plus half the skin of where the walk indexed it (or
    /// escaped too, and paired with the other escaped directly).
    fn patch(&mut self) {
        let (grid, escaped) = (&self.grid, &self.is_escaped);
        self.patched.clear();
        self.patched.extend(
            self.pairs
                .iter()
                .filter(|(_, [a, b])| !escaped[*a as usize] && !escaped[*b as usize]),
        );
        let radius = self.reach + 0.5 * self.skin;
        let oriented = |(ea, eb): (u32, u32)| {
            let (a, b) = (grid.entries()[ea as usize], grid.entries()[eb as usize]);
            if a < b {
                ([a, b], [ea, eb])
            } else {
                ([b, a], [eb, ea])
            }
        };
        for (n, &e) in self.escaped.iter().enumerate() {
            grid.for_each_entry_near(self.positions[e as usize], radius, |k| {
                if !escaped[k] {
                    self.patched.push(oriented((e, k as u32)));
                }
            });
            for &other in &self.escaped[n + 1..] {
                self.patched.push(oriented((e, other)));
            }
        }
    }

    fn walk(&mut self, positions: &[DVec3], members: &[u32], reach: f64, skin: f64) {
        self.grid.build(positions, members, reach + skin);
        let grid = &self.grid;
        self.pairs.clear();
        let entries = grid.entries().len();
        if entries < PARALLEL_WALK_FROM {
            grid.for_each_pair(|pair, at| self.pairs.push((pair, at)));
        } else {
            let starts: Vec<usize> = (0..entries).step_by(WALK_CHUNK).collect();
            let found: Vec<Vec<([u32; 2], [u32; 2])>> = starts
                .par_iter()
                .map(|&from| {
                    let mut found = Vec::new();
                    let range = from..(from + WALK_CHUNK).min(entries);
                    grid.for_each_pair_from(range, |pair, at| found.push((pair, at)));
                    found
                })
                .collect();
            found
                .into_iter()
                .for_each(|part| self.pairs.extend_from_slice(&part));
        }
        self.positions.clear();
        self.positions.extend_from_slice(grid.entry_positions());
        self.escaped.clear();
        self.is_escaped.clear();
        self.is_escaped.resize(entries, false);
        self.members.clear();
        self.members.extend_from_slice(members);
        self.reach = reach;
        self.skin = skin;
        self.valid = true;
    }

    /// The particle of each entry, in cell order.
    pub(crate) fn entries(&self) -> &[u32] {
        self.grid.entries()
    }

    /// The entries' positions this substep.
    pub(crate) fn positions(&self) -> &[DVec3] {
        &self.positions
    }

    /// This substep's candidates.
    pub(crate) fn pairs(&self) -> &[([u32; 2], [u32; 2])] {
        if self.escaped.is_empty() {
            &self.pairs
        } else {
            &self.patched
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic generator (no dependency for a test's noise).
    struct Noise(u64);

    impl Noise {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    /// Pairs closer than `reach`, from a fresh walk without skin.
    fn close_pairs(positions: &[DVec3], members: &[u32], reach: f64) -> Vec<[u32; 2]> {
        let mut grid = SpatialHash::default();
        grid.build(positions, members, reach);
        let mut out = Vec::new();
        grid.for_each_pair(|pair, [ea, eb]| {
            let (pa, pb) = (
                grid.entry_positions()[ea as usize],
                grid.entry_positions()[eb as usize],
            );
            if pa.distance(pb) < reach {
                out.push(pair);
            }
        });
        out.sort_unstable();
        out
    }

    /// Over a hundred substeps of random motion, slow with a few fast
    /// particles and every tenth substep fast for all, the list's
    /// candidates within reach are exactly the pairs within reach: kept
    /// whole, patched for the fast ones and walked afresh in turn.
    #[test]
    fn the_kept_list_misses_no_pair_in_reach() {
        let mut noise = Noise(0x9e37_79b9_7f4a_7c15);
        let n = 700;
        let mut positions: Vec<DVec3> = (0..n)
            .map(|_| DVec3::new(noise.next(), noise.next(), noise.next()) * 12.0)
            .collect();
        let members: Vec<u32> = (0..n as u32).collect();
        let (reach, skin) = (1.0, 0.5);
        let mut cache = PairCache::default();
        for substep in 0..100 {
            for (k, p) in positions.iter_mut().enumerate() {
                let step = match (substep % 10, substep < 50, k % 100) {
                    (9, _, _) => 1.0,
                    (_, true, 0) => 0.4,
                    _ => 0.02,
                };
                *p += DVec3::new(noise.next(), noise.next(), noise.next()) * step;
            }
            cache.update(&positions, &members, reach, skin);
            let mut kept: Vec<[u32; 2]> = cache
                .pairs()
                .iter()
                .filter(|(_, [ea, eb])| {
                    let p = cache.positions();
                    p[*ea as usize].distance(p[*eb as usize]) < reach
                })
                .map(|(pair, _)| *pair)
                .collect();
            kept.sort_unstable();
            assert_eq!(
                kept,
                close_pairs(&positions, &members, reach),
                "substep {substep}"
            );
            for (&e, p) in cache.entries().iter().zip(cache.positions()) {
                assert_eq!(positions[e as usize], *p);
            }
        }
        let served = (cache.walks, cache.patches, cache.reuses);
        assert!(cache.reuses > 10, "walked, patched, kept: {served:?}");
        assert!(cache.patches > 20, "walked, patched, kept: {served:?}");
        assert!(cache.walks >= 10, "walked, patched, kept: {served:?}");
    }

    /// Other members, or a forgotten list, are walked afresh.
    #[test]
    fn other_members_are_walked_afresh() {
        let positions: Vec<DVec3> = (0..10)
            .map(|i| DVec3::new(f64::from(i), 0.0, 0.0))
            .collect();
        let mut cache = PairCache::default();
        let all: Vec<u32> = (0..10).collect();
        cache.update(&positions, &all, 1.5, 0.5);
        cache.update(&positions, &all, 1.5, 0.5);
        assert_eq!((cache.walks, cache.reuses), (1, 1));
        cache.update(&positions, &all[..5], 1.5, 0.5);
        assert_eq!(cache.walks, 2);
        assert!(cache.entries().iter().all(|&e| e < 5));
        cache.forget();
        cache.update(&positions, &all[..5], 1.5, 0.5);
        assert_eq!(cache.walks, 3);
    }
}
