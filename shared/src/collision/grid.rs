//! Broad phase: a spatial hash over a uniform grid, rebuilt every substep in
//! linear time (counting sort of particles by hashed cell), queried over the
//! 3×3×3 cells around each particle. Cost is O(n + pairs) for particles of
//! similar size; the cell is the largest diameter plus the contact margin.
//!
//! Deterministic: buckets are filled in particle order, pairs are reported in a
//! fixed order, for any input.

use glam::DVec3;

/// Reusable broad-phase storage.
#[derive(Debug, Default)]
pub struct SpatialHash {
    cell: f64,
    mask: usize,
    start: Vec<u32>,
    entries: Vec<u32>,
    cells: Vec<[i64; 3]>,
}

#[inline]
fn hash(cell: [i64; 3], mask: usize) -> usize {
    // Teschner et al., "Optimized Spatial Hashing for Collision Detection" (2003).
    let h = (cell[0].wrapping_mul(73_856_093))
        ^ (cell[1].wrapping_mul(19_349_663))
        ^ (cell[2].wrapping_mul(83_492_791));
    (h as u64 as usize) & mask
}

impl SpatialHash {
    #[inline]
    fn cell_of(&self, p: DVec3) -> [i64; 3] {
        let q = p / self.cell;
        [q.x.floor() as i64, q.y.floor() as i64, q.z.floor() as i64]
    }

    /// Indexes `members` (particle indices) at `positions` with cells of size `cell`.
    pub fn build(&mut self, positions: &[DVec3], members: &[u32], cell: f64) {
        self.cell = cell.max(1.0e-6);
        let table = (members.len() * 2).next_power_of_two().max(64);
        self.mask = table - 1;
        self.start.clear();
        self.start.resize(table + 1, 0);
        self.cells.clear();
        for &m in members {
            let c = self.cell_of(positions[m as usize]);
            self.cells.push(c);
            self.start[hash(c, self.mask) + 1] += 1;
        }
        for i in 0..table {
            self.start[i + 1] += self.start[i];
        }
        let mut fill = self.start.clone();
        self.entries.clear();
        self.entries.resize(members.len(), 0);
        for (k, &m) in members.iter().enumerate() {
            let bucket = hash(self.cells[k], self.mask);
            self.entries[fill[bucket] as usize] = m;
            fill[bucket] += 1;
        }
    }

    /// Calls `f(i, j)` once for every pair of indexed particles in neighbouring
    /// cells with `i < j` (candidates: the caller checks the distance).
    pub fn for_each_pair(&self, members: &[u32], mut f: impl FnMut(u32, u32)) {
        let mut seen = [usize::MAX; 27];
        for (k, &i) in members.iter().enumerate() {
            let c = self.cells[k];
            let mut count = 0;
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        let bucket = hash([c[0] + dx, c[1] + dy, c[2] + dz], self.mask);
                        // Two neighbouring cells may share a bucket: visit it once.
                        if seen[..count].contains(&bucket) {
                            continue;
                        }
                        seen[count] = bucket;
                        count += 1;
                        let range = self.start[bucket] as usize..self.start[bucket + 1] as usize;
                        for &j in &self.entries[range] {
                            if j > i {
                                f(i, j);
                            }
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_exactly_the_pairs_a_brute_force_finds() {
        // A deterministic pseudo-random cloud.
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let positions: Vec<DVec3> = (0..500)
            .map(|_| DVec3::new(next() * 10.0, next() * 10.0, next() * 10.0))
            .collect();
        let members: Vec<u32> = (0..500).collect();
        let reach = 0.8;
        let mut grid = SpatialHash::default();
        grid.build(&positions, &members, reach);
        let mut found = Vec::new();
        grid.for_each_pair(&members, |i, j| {
            if positions[i as usize].distance(positions[j as usize]) < reach {
                found.push((i, j));
            }
        });
        found.sort();
        let mut expected = Vec::new();
        for i in 0..500u32 {
            for j in i + 1..500 {
                if positions[i as usize].distance(positions[j as usize]) < reach {
                    expected.push((i, j));
                }
            }
        }
        assert!(!expected.is_empty());
        assert_eq!(found, expected);
    }
}
