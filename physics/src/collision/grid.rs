//! Broad phase: a uniform grid rebuilt in linear time (counting
//! sort of particles by cell). Each particle is paired with the later entries of
//! its own cell and every entry of the 13 cells of the half-neighbourhood
//! "after" it (the other 13 of the 3×3×3 block pair with it from their side), so
//! every pair of neighbouring cells is visited once. Cost is O(n + pairs) for
//! particles of similar size; the cell is the largest diameter plus the contact
//! margin (and the neighbour list's skin, [`super::pairs`]).
//!
//! When the particles' bounding box holds few enough cells (a pile, a cloud), the
//! grid is dense: cells are numbered axis-major, so the entries are sorted in
//! space, a half-neighbourhood is five contiguous runs of entries and nothing
//! needs hashing or telling apart. Cells are numbered x-major, z fastest; in a
//! large grid the axes are taken in the order the particles themselves follow
//! instead (the one along which consecutive particles change cell least often
//! first: layers, then rows, for a pile built layer by layer), so that entry
//! order stays close to particle order and everything gathered by particle in
//! entry order (the cell-ordered copy, `local.rs`) reads memory forwards. Otherwise (a few particles spread far)
//! cells are hashed into a table; each entry keeps its cell so two cells that
//! share a bucket are told apart (no pair twice, none from a far cell). Either
//! way each entry's position is stored beside it, in entry order, so the
//! distance test of a candidate reads contiguous memory.
//!
//! Deterministic: entries are sorted stably in particle order, pairs are
//! reported in a fixed order, for any input.

use glam::DVec3;

/// The 13 neighbour offsets with `(dx, dy, dz)` lexicographically after
/// `(0, 0, 0)`: with the cell itself, half of the 3×3×3 block.
const FORWARD: [[i64; 3]; 13] = [
    [0, 0, 1],
    [0, 1, -1],
    [0, 1, 0],
    [0, 1, 1],
    [1, -1, -1],
    [1, -1, 0],
    [1, -1, 1],
    [1, 0, -1],
    [1, 0, 0],
    [1, 0, 1],
    [1, 1, -1],
    [1, 1, 0],
    [1, 1, 1],
];

/// A dense grid is used while it has at most this many cells per particle.
const DENSE_CELLS_PER_PARTICLE: usize = 8;

/// From this many particles a dense grid numbers its axes in the particles'
/// order. Below it the working set of the contacts fits in L2 whatever the
/// order, and the x-major order is kept: small scenes keep their results (the
/// pyramid's rest is sensitive to the order its contacts are solved in).
const MEMBER_ORDER_FROM: usize = 8192;

/// Reusable broad-phase storage.
#[derive(Debug, Default)]
pub struct SpatialHash {
    cell: f64,
    /// Dense: cells per axis, in numbering order (`None`: hashed, `mask + 1` buckets).
    dims: Option<[i64; 3]>,
    mask: usize,
    /// Entry range of each cell (dense) or bucket (hashed): `start[k]..start[k + 1]`.
    start: Vec<u32>,
    fill: Vec<u32>,
    /// Particle indices sorted by cell (dense) or bucket (hashed), stable.
    entries: Vec<u32>,
    /// The cell (when dense: relative to the grid's corner, its axes in
    /// numbering order) and position of each entry.
    entry_cells: Vec<[i64; 3]>,
    entry_positions: Vec<DVec3>,
    /// The cell of each member, in member order.
    cells: Vec<[i64; 3]>,
    /// Dense: the corner cell and the world axis of each numbering axis, so a
    /// point can be looked up ([`Self::for_each_near`]).
    corner: [i64; 3],
    axes: [usize; 3],
}

#[inline]
fn hash(cell: [i64; 3], mask: usize) -> usize {
    // Teschner et al., "Optimized Spatial Hashing for Collision Detection" (2003).
    let h = (cell[0].wrapping_mul(73_856_093))
        ^ (cell[1].wrapping_mul(19_349_663))
        ^ (cell[2].wrapping_mul(83_492_791));
    (h as u64 as usize) & mask
}

/// The three axes, from the one along which consecutive members change cell
/// least often to the one along which they change most often (ties in x, y, z
/// order): numbering cells in this order keeps entry order close to member order.
fn axes_in_member_order(cells: &[[i64; 3]]) -> [usize; 3] {
    let mut changes = [0usize; 3];
    for pair in cells.windows(2) {
        for (axis, count) in changes.iter_mut().enumerate() {
            *count += usize::from(pair[0][axis] != pair[1][axis]);
        }
    }
    let mut axes = [0, 1, 2];
    axes.sort_by_key(|&axis| changes[axis]);
    axes
}

impl SpatialHash {
    #[inline]
    fn cell_of(&self, p: DVec3) -> [i64; 3] {
        let q = p / self.cell;
        [q.x.floor() as i64, q.y.floor() as i64, q.z.floor() as i64]
    }

    /// The slot (dense cell number or hash bucket) of `cell`.
    #[inline]
    fn slot(&self, cell: [i64; 3]) -> usize {
        match self.dims {
            Some([_, ny, nz]) => ((cell[0] * ny + cell[1]) * nz + cell[2]) as usize,
            None => hash(cell, self.mask),
        }
    }

    /// Indexes `members` (particle indices) at `positions` with cells of size `cell`.
    pub fn build(&mut self, positions: &[DVec3], members: &[u32], cell: f64) {
        self.cell = cell.max(1.0e-6);
        self.cells.clear();
        let (mut lo, mut hi) = ([i64::MAX; 3], [i64::MIN; 3]);
        for &m in members {
            let c = self.cell_of(positions[m as usize]);
            for axis in 0..3 {
                lo[axis] = lo[axis].min(c[axis]);
                hi[axis] = hi[axis].max(c[axis]);
            }
            self.cells.push(c);
        }
        let limit = (members.len() * DENSE_CELLS_PER_PARTICLE).max(64) as i128;
        let extent = |axis: usize| i128::from(hi[axis]) - i128::from(lo[axis]) + 1;
        let dense = !members.is_empty() && extent(0) * extent(1) * extent(2) <= limit;
        let slots = if dense {
            let axes = if members.len() >= MEMBER_ORDER_FROM {
                axes_in_member_order(&self.cells)
            } else {
                [0, 1, 2]
            };
            let dims = axes.map(|axis| hi[axis] - lo[axis] + 1);
            for c in &mut self.cells {
                *c = axes.map(|axis| c[axis] - lo[axis]);
            }
            self.dims = Some(dims);
            self.corner = lo;
            self.axes = axes;
            (dims[0] * dims[1] * dims[2]) as usize
        } else {
            self.dims = None;
            let table = (members.len() * 2).next_power_of_two().max(64);
            self.mask = table - 1;
            table
        };
        self.start.clear();
        self.start.resize(slots + 1, 0);
        for k in 0..self.cells.len() {
            let s = self.slot(self.cells[k]);
            self.start[s + 1] += 1;
        }
        for i in 0..slots {
            self.start[i + 1] += self.start[i];
        }
        self.fill.clear();
        self.fill.extend_from_slice(&self.start[..slots]);
        self.entries.clear();
        self.entries.resize(members.len(), 0);
        self.entry_cells.clear();
        self.entry_cells.resize(members.len(), [0; 3]);
        self.entry_positions.clear();
        self.entry_positions.resize(members.len(), DVec3::ZERO);
        for (k, &m) in members.iter().enumerate() {
            let c = self.cells[k];
            let s = self.slot(c);
            let e = self.fill[s] as usize;
            self.fill[s] += 1;
            self.entries[e] = m;
            self.entry_cells[e] = c;
            self.entry_positions[e] = positions[m as usize];
        }
    }

    /// The indexed particles in entry (cell) order.
    pub fn entries(&self) -> &[u32] {
        &self.entries
    }

    /// The position of each entry, as it was at [`Self::build`].
    pub fn entry_positions(&self) -> &[DVec3] {
        &self.entry_positions
    }

    /// Calls `f([i, j], [ei, ej])` once, with particle `i < j` at entries `ei`
    /// and `ej`, for every pair of indexed particles closer than the cell size
    /// (candidates: the caller applies its own test, which must not reach
    /// further than the cell). Pairs come in entry order.
    pub fn for_each_pair(&self, f: impl FnMut([u32; 2], [u32; 2])) {
        self.for_each_pair_from(0..self.entries.len(), f);
    }

    /// [`Self::for_each_pair`] for the pairs reported from the entries in
    /// `from` (each pair is reported from one of its entries): the walks of
    /// consecutive ranges, one after another, are the whole walk, so ranges
    /// can be walked apart (in parallel) and their pairs joined in order.
    pub fn for_each_pair_from(
        &self,
        from: std::ops::Range<usize>,
        mut f: impl FnMut([u32; 2], [u32; 2]),
    ) {
        let reach2 = self.cell * self.cell;
        let mut visit = |e: usize, range: std::ops::Range<usize>, cell: Option<[i64; 3]>| {
            let (i, p) = (self.entries[e], self.entry_positions[e]);
            for k in range {
                if cell.is_some_and(|c| self.entry_cells[k] != c) {
                    continue;
                }
                if self.entry_positions[k].distance_squared(p) < reach2 {
                    let j = self.entries[k];
                    if i < j {
                        f([i, j], [e as u32, k as u32]);
                    } else {
                        f([j, i], [k as u32, e as u32]);
                    }
                }
            }
        };
        match self.dims {
            Some([nx, ny, nz]) => {
                // (x, y, z: the axes in numbering order.) The entries of cells
                // (x, y, z0..=z1): one contiguous run.
                let run = |x: i64, y: i64, z0: i64, z1: i64| {
                    let first = ((x * ny + y) * nz + z0) as usize;
                    let last = ((x * ny + y) * nz + z1) as usize;
                    self.start[first] as usize..self.start[last + 1] as usize
                };
                for e in from {
                    let [x, y, z] = self.entry_cells[e];
                    let (z0, z1) = ((z - 1).max(0), (z + 1).min(nz - 1));
                    // The later entries of this cell, then those of cell z + 1.
                    visit(e, e + 1..run(x, y, z, z1).end, None);
                    if y + 1 < ny {
                        visit(e, run(x, y + 1, z0, z1), None);
                    }
                    if x + 1 < nx {
                        for yy in (y - 1).max(0)..=(y + 1).min(ny - 1) {
                            visit(e, run(x + 1, yy, z0, z1), None);
                        }
                    }
                }
            }
            None => {
                for e in from {
                    let c = self.entry_cells[e];
                    let own = self.bucket(c);
                    visit(e, own.start.max(e + 1)..own.end, Some(c));
                    // Entries of the bucket before `e` that are in this cell were
                    // paired when they were visited; the rest are other cells.
                    for d in FORWARD {
                        let n = [c[0] + d[0], c[1] + d[1], c[2] + d[2]];
                        visit(e, self.bucket(n), Some(n));
                    }
                }
            }
        }
    }

    /// Calls `f` exactly as [`Self::for_each_pair`] would, in the same order,
    /// for the pairs of which at least one entry is `marked`, visiting only
    /// the marked entries' neighbourhoods: a few large shapes among many
    /// small ones (the hulls among free spheres) then cost their own
    /// neighbourhoods, not every pair of small ones.
    ///
    /// The order is that of the full walk: a dense grid reports each pair
    /// from its lower entry, the later entries in ascending order (the
    /// neighbour runs it visits are numbered after it); a hashed grid from
    /// the entry whose cell the other's lies forward of ([`FORWARD`]), or
    /// the lower one in one cell, its own cell first, then by offset.
    pub fn for_each_pair_marked(
        &self,
        marked: impl Fn(u32) -> bool,
        mut f: impl FnMut([u32; 2], [u32; 2]),
    ) {
        let reach2 = self.cell * self.cell;
        // (reporting entry, offset rank, other entry): the full walk's order.
        let mut found: Vec<(u32, u8, u32)> = Vec::new();
        for e in 0..self.entries.len() {
            if !marked(self.entries[e]) {
                continue;
            }
            let (c, p) = (self.entry_cells[e], self.entry_positions[e]);
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        let d = [dx, dy, dz];
                        let n = [c[0] + dx, c[1] + dy, c[2] + dz];
                        let Some(range) = self.cell_entries(n) else {
                            continue;
                        };
                        for k in range {
                            if k == e
                                || self.entry_cells[k] != n
                                || self.entry_positions[k].distance_squared(p) >= reach2
                            {
                                continue;
                            }
                            found.push(self.reported(e, k, d));
                        }
                    }
                }
            }
        }
        found.sort_unstable();
        found.dedup();
        for (e, _, k) in found {
            let (i, j) = (self.entries[e as usize], self.entries[k as usize]);
            if i < j {
                f([i, j], [e, k]);
            } else {
                f([j, i], [k, e]);
            }
        }
    }

    /// Where the full walk reports the pair of entries `e` and `k`, the
    /// cell of `k` being `e`'s moved by `d`: as (reporting entry, rank of
    /// the offset it is found at, other entry).
    fn reported(&self, e: usize, k: usize, d: [i64; 3]) -> (u32, u8, u32) {
        let (e32, k32) = (e as u32, k as u32);
        if self.dims.is_some() || d == [0, 0, 0] {
            return (e32.min(k32), 0, e32.max(k32));
        }
        let back = d.map(|v| -v);
        match FORWARD.iter().position(|&f| f == d) {
            Some(rank) => (e32, rank as u8 + 1, k32),
            None => {
                let rank = FORWARD.iter().position(|&f| f == back).unwrap_or(0);
                (k32, rank as u8 + 1, e32)
            }
        }
    }

    /// The entry range that holds cell `cell` (dense: its own run, `None`
    /// outside the grid; hashed: its bucket, shared with other cells).
    fn cell_entries(&self, cell: [i64; 3]) -> Option<std::ops::Range<usize>> {
        match self.dims {
            Some(dims) => {
                if (0..3).any(|a| cell[a] < 0 || cell[a] >= dims[a]) {
                    return None;
                }
                let s = self.slot(cell);
                Some(self.start[s] as usize..self.start[s + 1] as usize)
            }
            None => Some(self.bucket(cell)),
        }
    }

    /// Calls `f(i)` for every indexed particle `i` in a cell that a sphere of
    /// `reach` around `p` touches (candidates: the caller tests distances).
    /// A query of a grid of points that do not move, from points that do.
    pub fn for_each_near(&self, p: DVec3, reach: f64, mut f: impl FnMut(u32)) {
        self.for_each_entry_near(p, reach, |k| f(self.entries[k]));
    }

    /// [`Self::for_each_near`] by entry: `f(k)` for the entries `k` of those
    /// cells, in entry order within each cell.
    pub fn for_each_entry_near(&self, p: DVec3, reach: f64, mut f: impl FnMut(usize)) {
        if self.entries.is_empty() {
            return;
        }
        let (lo, hi) = (self.cell_of(p - reach), self.cell_of(p + reach));
        match self.dims {
            Some(dims) => {
                // Into the numbering's axes, clipped to the grid.
                let span = |k: usize| {
                    let axis = self.axes[k];
                    let from = (lo[axis] - self.corner[axis]).max(0);
                    let to = (hi[axis] - self.corner[axis]).min(dims[k] - 1);
                    from..=to
                };
                let (zs, nz) = (span(2), dims[2]);
                if zs.is_empty() {
                    return;
                }
                for x in span(0) {
                    for y in span(1) {
                        let first = ((x * dims[1] + y) * nz + zs.start()) as usize;
                        let last = ((x * dims[1] + y) * nz + zs.end()) as usize;
                        let run = self.start[first] as usize..self.start[last + 1] as usize;
                        run.for_each(&mut f);
                    }
                }
            }
            None => {
                for x in lo[0]..=hi[0] {
                    for y in lo[1]..=hi[1] {
                        for z in lo[2]..=hi[2] {
                            let cell = [x, y, z];
                            for k in self.bucket(cell) {
                                if self.entry_cells[k] == cell {
                                    f(k);
                                }
                            }
                        }
                    }
                }
            }
        }
    }

    /// The entry range of the bucket `cell` hashes to.
    #[inline]
    fn bucket(&self, cell: [i64; 3]) -> std::ops::Range<usize> {
        let b = hash(cell, self.mask);
        self.start[b] as usize..self.start[b + 1] as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic pseudo-random number in [0, 1).
    fn source(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// The grid reports exactly the pairs a brute force finds, each once.
    fn matches_brute_force(positions: &[DVec3], reach: f64, dense: bool) {
        let members: Vec<u32> = (0..positions.len() as u32).collect();
        let mut grid = SpatialHash::default();
        grid.build(positions, &members, reach);
        assert_eq!(grid.dims.is_some(), dense, "dense grid expected: {dense}");
        let mut found = Vec::new();
        grid.for_each_pair(|[i, j], [ei, ej]| {
            assert!(i < j);
            assert_eq!(grid.entries()[ei as usize], i);
            assert_eq!(grid.entries()[ej as usize], j);
            if positions[i as usize].distance(positions[j as usize]) < reach {
                found.push((i, j));
            }
        });
        found.sort();
        let mut expected = Vec::new();
        for i in 0..positions.len() as u32 {
            for j in i + 1..positions.len() as u32 {
                if positions[i as usize].distance(positions[j as usize]) < reach {
                    expected.push((i, j));
                }
            }
        }
        assert!(!expected.is_empty());
        assert_eq!(found, expected);
    }

    #[test]
    fn dense_grid_finds_exactly_the_pairs_a_brute_force_finds() {
        let mut next = source(12345);
        let positions: Vec<DVec3> = (0..500)
            .map(|_| DVec3::new(next() * 10.0 - 5.0, next() * 10.0, next() * 10.0 - 3.0))
            .collect();
        matches_brute_force(&positions, 0.8, true);
    }

    #[test]
    fn dense_cells_are_numbered_in_the_members_own_order() {
        // A lattice made layer by layer (y), row by row (z), x fastest, one
        // particle per cell: entry order is member order.
        let mut positions = Vec::new();
        for y in 0..16 {
            for z in 0..24 {
                for x in 0..25 {
                    positions.push(DVec3::new(x as f64, y as f64, z as f64) + 0.5);
                }
            }
        }
        let members: Vec<u32> = (0..positions.len() as u32).collect();
        let mut grid = SpatialHash::default();
        grid.build(&positions, &members, 1.0);
        assert!(members.len() >= MEMBER_ORDER_FROM);
        assert_eq!(grid.dims, Some([16, 24, 25]));
        assert_eq!(grid.entries(), &members[..]);
        // And the pairs of cells numbered that way are still exactly the right ones.
        matches_brute_force(&positions, 1.5, true);
    }

    /// A query finds every indexed point within its reach (and, in a dense
    /// grid numbered in the members' order, with the axes permuted, still
    /// exactly those cells).
    fn near_matches_brute_force(positions: &[DVec3], cell: f64, dense: bool) {
        let members: Vec<u32> = (0..positions.len() as u32).collect();
        let mut grid = SpatialHash::default();
        grid.build(positions, &members, cell);
        assert_eq!(grid.dims.is_some(), dense);
        let mut next = source(99);
        for _ in 0..200 {
            let k = (next() * positions.len() as f64) as usize;
            let p = positions[k] + DVec3::new(next(), next(), next()) * cell - cell * 0.5;
            let reach = cell * (0.2 + 2.0 * next());
            let mut found = Vec::new();
            grid.for_each_near(p, reach, |i| {
                if positions[i as usize].distance(p) < reach {
                    found.push(i);
                }
            });
            found.sort();
            let expected: Vec<u32> = (0..positions.len() as u32)
                .filter(|&i| positions[i as usize].distance(p) < reach)
                .collect();
            assert_eq!(found, expected);
        }
    }

    #[test]
    fn near_queries_find_exactly_what_a_brute_force_finds() {
        let mut next = source(4242);
        let cloud: Vec<DVec3> = (0..400)
            .map(|_| DVec3::new(next() * 8.0 - 4.0, next() * 3.0, next() * 5.0))
            .collect();
        near_matches_brute_force(&cloud, 0.7, true);
        // From 8,192 members the dense grid permutes its axes.
        let layered: Vec<DVec3> = (0..9000)
            .map(|k| DVec3::new((k % 30) as f64, (k / 900) as f64, ((k / 30) % 30) as f64) * 0.4)
            .collect();
        near_matches_brute_force(&layered, 0.5, true);
        let far: Vec<DVec3> = (0..300)
            .map(|_| DVec3::new(next(), next(), next()) * 2000.0)
            .collect();
        near_matches_brute_force(&far, 1.0, false);
    }

    /// The pairs of marked entries come exactly as the full walk gives
    /// them, in its order.
    fn marked_pairs_match_the_full_walk(positions: &[DVec3], cell: f64, dense: bool) {
        let members: Vec<u32> = (0..positions.len() as u32).collect();
        let mut grid = SpatialHash::default();
        grid.build(positions, &members, cell);
        assert_eq!(grid.dims.is_some(), dense);
        for every in [1, 7, 50] {
            let marked = |i: u32| i % every == every / 2;
            let mut walked = Vec::new();
            grid.for_each_pair(|pair, entries| {
                if marked(pair[0]) || marked(pair[1]) {
                    walked.push((pair, entries));
                }
            });
            let mut found = Vec::new();
            grid.for_each_pair_marked(marked, |pair, entries| found.push((pair, entries)));
            assert!(!walked.is_empty());
            assert_eq!(found, walked, "every {every}th marked");
        }
    }

    #[test]
    fn marked_pairs_come_as_the_full_walk_gives_them() {
        let mut next = source(31337);
        let cloud: Vec<DVec3> = (0..600)
            .map(|_| DVec3::new(next() * 10.0 - 5.0, next() * 4.0, next() * 10.0 - 3.0))
            .collect();
        marked_pairs_match_the_full_walk(&cloud, 0.9, true);
        let mut clusters = Vec::new();
        for _ in 0..40 {
            let centre = DVec3::new(next(), next(), next()) * 1000.0 - 500.0;
            for _ in 0..12 {
                clusters.push(centre + DVec3::new(next(), next(), next()) * 2.5);
            }
        }
        marked_pairs_match_the_full_walk(&clusters, 0.8, false);
    }

    #[test]
    fn hashed_grid_finds_exactly_the_pairs_a_brute_force_finds() {
        // 50 tight clusters scattered over a kilometre: far too many cells for a
        // dense grid, and a small table, so distinct cells share buckets.
        let mut next = source(777);
        let mut positions = Vec::new();
        for _ in 0..50 {
            let centre = DVec3::new(next(), next(), next()) * 1000.0 - 500.0;
            for _ in 0..10 {
                positions.push(centre + DVec3::new(next(), next(), next()) * 2.0);
            }
        }
        matches_brute_force(&positions, 0.8, false);
    }
}
