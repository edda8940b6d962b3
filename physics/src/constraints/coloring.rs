//! Graph colouring of constraints into independent batches.
//!
//! Two constraints conflict when they move a common particle. Within one colour
//! no two constraints conflict, so a Gauss-Seidel sweep over a colour is free of
//! read-after-write chains and the CPU overlaps consecutive projections (and a
//! colour could be split across threads). Immovable particles are never written,
//! so they create no conflict. Greedy, first-fit, in insertion order: the result
//! is deterministic and keeps the insertion order within each colour.

/// Colours beyond this share one overflow batch, solved last in insertion order
/// (Box2D v3 does the same), so a pathological hub costs order, never correctness.
pub const MAX_COLORS: usize = 64;

/// Constraints are coloured in chunks of this many, in the order given: within
/// a chunk, batches of independent constraints (no read-after-write chain);
/// chunk after chunk, the sweep walks memory forwards, so a large world is
/// solved from cache instead of every colour touching every particle.
pub const CHUNK: usize = 4096;

/// A solve order: `order[k]` is the insertion index of the k-th constraint to
/// solve; `starts[b]..starts[b + 1]` is batch `b`'s slice of `order`, and
/// `independent[b]` says whether its constraints are free of conflicts (a
/// colour) or not (an overflow batch, or the single batch of a sequential order).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Batches {
    pub order: Vec<u32>,
    pub starts: Vec<u32>,
    pub independent: Vec<bool>,
}

impl Batches {
    /// Whether batch `index` holds only independent constraints.
    pub fn independent(&self, index: usize) -> bool {
        self.independent.get(index).copied().unwrap_or(false)
    }

    /// Number of batches.
    pub fn count(&self) -> usize {
        self.starts.len().saturating_sub(1)
    }

    /// The identity order in one (dependent) batch.
    pub fn sequential(count: usize) -> Self {
        Self {
            order: (0..count as u32).collect(),
            starts: vec![0, count as u32],
            independent: vec![false],
        }
    }
}

/// Colours `count` constraints, chunk by chunk ([`CHUNK`]). `visit(i, f)` calls
/// `f` with every particle index constraint `i` may move; `movable(p)` says
/// whether particle `p` can move.
pub fn color(
    count: usize,
    particle_count: usize,
    movable: impl Fn(u32) -> bool,
    mut visit: impl FnMut(usize, &mut dyn FnMut(u32)),
) -> Batches {
    let mut used = vec![0u64; particle_count];
    let mut touched: Vec<u32> = Vec::new();
    let mut batches = Batches {
        order: Vec::with_capacity(count),
        starts: vec![0],
        independent: Vec::new(),
    };
    let mut colors: Vec<u8> = Vec::with_capacity(CHUNK.min(count));
    let mut chunk_start = 0;
    while chunk_start < count {
        let chunk_end = (chunk_start + CHUNK).min(count);
        colors.clear();
        let mut per_color = [0u32; MAX_COLORS + 1];
        for i in chunk_start..chunk_end {
            let mut taken = 0u64;
            visit(i, &mut |p| {
                if movable(p) {
                    taken |= used[p as usize];
                }
            });
            let color = (!taken).trailing_zeros() as usize; // 64 when all taken: overflow
            if color < MAX_COLORS {
                let bit = 1u64 << color;
                visit(i, &mut |p| {
                    if movable(p) {
                        if used[p as usize] == 0 {
                            touched.push(p);
                        }
                        used[p as usize] |= bit;
                    }
                });
            }
            colors.push(color as u8);
            per_color[color] += 1;
        }
        // Stable counting sort of the chunk by colour, dropping empty colours.
        let base = batches.order.len() as u32;
        let mut offsets = [0u32; MAX_COLORS + 1];
        let mut running = 0u32;
        for (color, &n) in per_color.iter().enumerate() {
            offsets[color] = running;
            if n > 0 {
                running += n;
                batches.starts.push(base + running);
                batches.independent.push(color < MAX_COLORS);
            }
        }
        batches
            .order
            .resize(base as usize + (chunk_end - chunk_start), 0);
        for (k, &color) in colors.iter().enumerate() {
            let slot = &mut offsets[color as usize];
            batches.order[(base + *slot) as usize] = (chunk_start + k) as u32;
            *slot += 1;
        }
        for p in touched.drain(..) {
            used[p as usize] = 0;
        }
        chunk_start = chunk_end;
    }
    batches
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_batch_holds_two_constraints_on_one_particle() {
        // A 20×20 grid of particles with horizontal, vertical and diagonal pairs.
        let n = 20u32;
        let mut pairs = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let id = j * n + i;
                if i + 1 < n {
                    pairs.push((id, id + 1));
                }
                if j + 1 < n {
                    pairs.push((id, id + n));
                }
                if i + 1 < n && j + 1 < n {
                    pairs.push((id, id + n + 1));
                    pairs.push((id + 1, id + n));
                }
            }
        }
        let batches = color(
            pairs.len(),
            (n * n) as usize,
            |_| true,
            |i, f| {
                f(pairs[i].0);
                f(pairs[i].1);
            },
        );
        assert_eq!(batches.order.len(), pairs.len());
        let mut seen = vec![false; pairs.len()];
        for &i in &batches.order {
            assert!(!seen[i as usize], "constraint {i} scheduled twice");
            seen[i as usize] = true;
        }
        assert!(batches.count() <= 12, "{} colours", batches.count());
        for c in 0..batches.count() {
            let mut touched = vec![false; (n * n) as usize];
            for &i in &batches.order[batches.starts[c] as usize..batches.starts[c + 1] as usize] {
                for p in [pairs[i as usize].0, pairs[i as usize].1] {
                    assert!(!touched[p as usize], "colour {c} moves particle {p} twice");
                    touched[p as usize] = true;
                }
            }
        }
    }

    #[test]
    fn chunks_of_a_large_grid_are_each_conflict_free() {
        let n = 120u32;
        let mut pairs = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let id = j * n + i;
                if i + 1 < n {
                    pairs.push((id, id + 1));
                }
                if j + 1 < n {
                    pairs.push((id, id + n));
                }
            }
        }
        assert!(pairs.len() > 3 * CHUNK);
        let batches = color(
            pairs.len(),
            (n * n) as usize,
            |_| true,
            |i, f| {
                f(pairs[i].0);
                f(pairs[i].1);
            },
        );
        let mut seen = vec![false; pairs.len()];
        for &i in &batches.order {
            assert!(!std::mem::replace(&mut seen[i as usize], true), "{i} twice");
        }
        assert!(seen.iter().all(|&s| s));
        for b in 0..batches.count() {
            assert!(batches.independent(b));
            let mut touched = vec![false; (n * n) as usize];
            for &i in &batches.order[batches.starts[b] as usize..batches.starts[b + 1] as usize] {
                for p in [pairs[i as usize].0, pairs[i as usize].1] {
                    assert!(!std::mem::replace(&mut touched[p as usize], true));
                }
            }
        }
        // Chunks follow the given order: the first batch holds only early constraints.
        let first = &batches.order[..batches.starts[1] as usize];
        assert!(first.iter().all(|&i| (i as usize) < CHUNK));
    }

    #[test]
    fn immovable_hub_does_not_serialise() {
        // 100 pairs all sharing immovable particle 0: one colour suffices.
        let batches = color(
            100,
            101,
            |p| p != 0,
            |i, f| {
                f(0);
                f(i as u32 + 1);
            },
        );
        assert_eq!(batches.count(), 1);
    }

    #[test]
    fn movable_hub_overflows_past_64_colours() {
        let batches = color(
            100,
            101,
            |_| true,
            |i, f| {
                f(0);
                f(i as u32 + 1);
            },
        );
        assert_eq!(batches.count(), MAX_COLORS + 1);
        assert_eq!(batches.order.len(), 100);
    }
}
