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

/// A solve order: `order[k]` is the insertion index of the k-th constraint to
/// solve; `starts[c]..starts[c + 1]` is colour `c`'s slice of `order`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Batches {
    pub order: Vec<u32>,
    pub starts: Vec<u32>,
    /// The last batch is the overflow batch: its constraints may conflict.
    pub overflow: bool,
}

impl Batches {
    /// Whether batch `index` holds only independent constraints.
    pub fn independent(&self, index: usize) -> bool {
        !(self.overflow && index + 1 == self.count())
    }

    /// Number of batches (colours, plus the overflow batch if used).
    pub fn count(&self) -> usize {
        self.starts.len().saturating_sub(1)
    }

    /// The identity order in one batch.
    pub fn sequential(count: usize) -> Self {
        Self {
            order: (0..count as u32).collect(),
            starts: vec![0, count as u32],
            overflow: true,
        }
    }
}

/// Colours `count` constraints. `visit(i, f)` calls `f` with every particle index
/// constraint `i` may move; `movable(p)` says whether particle `p` can move.
pub fn color(
    count: usize,
    particle_count: usize,
    movable: impl Fn(u32) -> bool,
    mut visit: impl FnMut(usize, &mut dyn FnMut(u32)),
) -> Batches {
    let mut used = vec![0u64; particle_count];
    let mut colors = Vec::with_capacity(count);
    let mut per_color = [0u32; MAX_COLORS + 1];
    for i in 0..count {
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
                    used[p as usize] |= bit;
                }
            });
        }
        colors.push(color as u8);
        per_color[color] += 1;
    }
    // Stable counting sort by colour, dropping empty colours.
    let mut starts = vec![0u32];
    let mut offsets = [0u32; MAX_COLORS + 1];
    let mut running = 0u32;
    for (color, &n) in per_color.iter().enumerate() {
        offsets[color] = running;
        if n > 0 {
            running += n;
            starts.push(running);
        }
    }
    let mut order = vec![0u32; count];
    for (i, &color) in colors.iter().enumerate() {
        let slot = &mut offsets[color as usize];
        order[*slot as usize] = i as u32;
        *slot += 1;
    }
    Batches {
        order,
        starts,
        overflow: per_color[MAX_COLORS] > 0,
    }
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
