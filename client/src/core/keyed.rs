//! [`Keyed`]: one kind of entity of a snapshot (bodies by id, particles by
//! index) as a flat array sorted by key. A bot files tens of snapshots a
//! second, each with tens to hundreds of entities: a sorted array takes a
//! decoded part with one append (the codec writes a part's entities in key
//! order) and answers a lookup with a binary search, where a tree map paid
//! an allocation and a pointer walk per entity.

use std::ops::{Bound, RangeBounds};

use quiver_protocol::datagram::{BodyState, ParticleState};

/// What an entity is filed by.
pub trait Key: Copy {
    fn key(&self) -> u32;
}

impl Key for BodyState {
    fn key(&self) -> u32 {
        self.id
    }
}

impl Key for ParticleState {
    fn key(&self) -> u32 {
        self.index
    }
}

impl<T: Key> Key for (f64, T) {
    fn key(&self) -> u32 {
        self.1.key()
    }
}

/// Entities sorted by key, each key once.
#[derive(Clone, Debug, PartialEq)]
pub struct Keyed<T> {
    items: Vec<T>,
}

impl<T> Default for Keyed<T> {
    fn default() -> Self {
        Self { items: Vec::new() }
    }
}

impl<T: Key> Keyed<T> {
    /// The entity filed under `key`.
    pub fn get(&self, key: &u32) -> Option<&T> {
        self.items
            .binary_search_by_key(key, Key::key)
            .ok()
            .map(|i| &self.items[i])
    }

    pub fn contains_key(&self, key: &u32) -> bool {
        self.get(key).is_some()
    }

    /// Files every entity of `new`; one filed again replaces the old, and
    /// a later duplicate within `new` wins, as inserting one by one would.
    pub fn merge(&mut self, new: impl IntoIterator<Item = T>) {
        let start = self.items.len();
        self.items.extend(new);
        let appended = &self.items[start..];
        let in_order = appended.windows(2).all(|w| w[0].key() < w[1].key())
            && match (start.checked_sub(1), appended.first()) {
                (Some(last), Some(first)) => self.items[last].key() < first.key(),
                _ => true,
            };
        if in_order {
            return;
        }
        if appended.windows(2).all(|w| w[0].key() < w[1].key()) {
            self.update_sorted(start);
            return;
        }
        // Stable: of equal keys the one filed last comes last, and is kept.
        self.items.sort_by_key(Key::key);
        self.items.dedup_by(|later, kept| {
            let same = later.key() == kept.key();
            if same {
                *kept = *later;
            }
            same
        });
    }

    /// PERF: files the sorted run `items[start..]` into the sorted
    /// `items[..start]` in one walk of both: entities already filed are
    /// replaced in place (an entity's newest state filed over its older one,
    /// the usual case), and only new keys are moved and merged in. No
    /// allocation when every key was filed before.
    fn update_sorted(&mut self, start: usize) {
        let (old, new) = self.items.split_at_mut(start);
        let (mut i, mut kept) = (0, 0);
        for k in 0..new.len() {
            let key = new[k].key();
            while i < old.len() && old[i].key() < key {
                i += 1;
            }
            if i < old.len() && old[i].key() == key {
                old[i] = new[k];
            } else {
                new[kept] = new[k];
                kept += 1;
            }
        }
        self.items.truncate(start + kept);
        if kept > 0 {
            // Two sorted runs with no key in both: a stable sort merges them.
            self.items.sort_by_key(Key::key);
        }
    }

    /// The entities with keys in `range`, in key order.
    pub fn range(&self, range: impl RangeBounds<u32>) -> &[T] {
        let from = match range.start_bound() {
            Bound::Included(&k) => self.items.partition_point(|x| x.key() < k),
            Bound::Excluded(&k) => self.items.partition_point(|x| x.key() <= k),
            Bound::Unbounded => 0,
        };
        let to = match range.end_bound() {
            Bound::Included(&k) => self.items.partition_point(|x| x.key() <= k),
            Bound::Excluded(&k) => self.items.partition_point(|x| x.key() < k),
            Bound::Unbounded => self.items.len(),
        };
        &self.items[from..to.max(from)]
    }

    pub fn keys(&self) -> impl DoubleEndedIterator<Item = u32> + '_ {
        self.items.iter().map(Key::key)
    }
}

impl<T> Keyed<T> {
    /// Empties it, keeping its capacity for the next snapshot's entities.
    pub fn clear(&mut self) {
        self.items.clear();
    }
}

impl<T> Keyed<T> {
    /// The entities in key order.
    pub fn values(&self) -> std::slice::Iter<'_, T> {
        self.items.iter()
    }

    pub fn as_slice(&self) -> &[T] {
        &self.items
    }

    pub fn len(&self) -> usize {
        self.items.len()
    }

    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(index: u32, x: i32) -> ParticleState {
        ParticleState {
            index,
            position: [x, 0, 0],
            velocity: [0; 3],
        }
    }

    fn xs(k: &Keyed<ParticleState>) -> Vec<(u32, i32)> {
        k.values().map(|p| (p.index, p.position[0])).collect()
    }

    #[test]
    fn merging_files_by_key_and_the_last_filed_wins() {
        let mut k = Keyed::default();
        k.merge([p(2, 1), p(5, 1)]);
        k.merge([p(7, 1)]);
        assert_eq!(xs(&k), [(2, 1), (5, 1), (7, 1)]);
        // Out of order, replacing 5, with 3 twice in one part.
        k.merge([p(5, 2), p(3, 1), p(0, 1), p(3, 2)]);
        assert_eq!(xs(&k), [(0, 1), (2, 1), (3, 2), (5, 2), (7, 1)]);
        assert_eq!(k.get(&3).map(|p| p.position[0]), Some(2));
        assert_eq!(k.get(&4), None);
        assert!(k.contains_key(&7) && !k.contains_key(&8));
    }

    #[test]
    fn a_sorted_run_over_filed_keys_replaces_them_and_adds_the_new() {
        let mut k = Keyed::default();
        k.merge([1, 3, 5, 7].map(|i| p(i, 0)));
        // Interleaved with the filed keys, sorted itself.
        k.merge([p(0, 1), p(3, 1), p(4, 1), p(7, 1), p(9, 1)]);
        assert_eq!(
            xs(&k),
            [(0, 1), (1, 0), (3, 1), (4, 1), (5, 0), (7, 1), (9, 1)]
        );
        // Only keys filed before: replaced where they are.
        k.merge([p(1, 2), p(5, 2)]);
        assert_eq!(
            xs(&k),
            [(0, 1), (1, 2), (3, 1), (4, 1), (5, 2), (7, 1), (9, 1)]
        );
    }

    #[test]
    fn a_range_is_the_slice_of_its_keys() {
        let mut k = Keyed::default();
        k.merge([1, 3, 5, 7].map(|i| p(i, 0)));
        let keys = |s: &[ParticleState]| s.iter().map(|p| p.index).collect::<Vec<_>>();
        assert_eq!(keys(k.range(3..)), [3, 5, 7]);
        assert_eq!(keys(k.range(..5)), [1, 3]);
        assert_eq!(keys(k.range(2..=5)), [3, 5]);
        assert!(k.range(8..).is_empty());
        assert!(k.range((Bound::Excluded(7), Bound::Unbounded)).is_empty());
        assert_eq!(k.keys().collect::<Vec<_>>(), [1, 3, 5, 7]);
    }
}
