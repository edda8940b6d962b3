//! Interest management for many players: which entities are near a client's
//! avatar, found in a grid built once per snapshot and shared by every
//! client, so that a client's priority accumulators visit only what is near
//! it, plus a slice of the rest ([`far_slice`]), never the whole world.
//!
//! The grid is two-dimensional (x and z: worlds spread over the ground, and
//! a tall one only makes more candidates, not wrong ones), its cells a
//! quarter of the radius wide, so a query reads the cells the disc of the
//! radius touches, row by row, about 1.6 times the disc's area (cells as
//! wide as the radius would read 3 × 3 of them, nearly three times the
//! disc: in a small world, all of it), and checks each candidate's distance
//! in 3D. It is a counting sort of the entities by cell: flat arrays, no
//! map, built in one pass, the positions kept in cell order beside the ids
//! so that a query reads memory in order.

use std::ops::Range;

use quiver_physics::{DVec3, World};
use quiver_protocol::snapshot::quantize;

use super::snapshot::{EntityId, Frame};

/// Entities beyond the interest radius that each client looks at per
/// snapshot: the whole world when it has no more, else a window moving
/// through it, so each far entity is looked at every `entities / FAR_SLICE`
/// snapshots and a client's cost stays the same however large the world.
pub const FAR_SLICE: usize = 32;

/// The smallest interest radius a scene gets by default (m): a scene
/// smaller than about four times this is near to every player whole.
pub const MIN_SCENE_RADIUS: f64 = 10.0;

/// The interest radius of a scene that does not set one: a quarter of the
/// diagonal of the ground its movable particles and `spawn` points cover,
/// at least [`MIN_SCENE_RADIUS`]. Players then see their part of a large
/// world at full rate and the rest of it slowly, and a small world whole.
pub fn scene_radius(world: &World, spawn: &[DVec3]) -> f64 {
    let particles = world.particles();
    let movable = particles
        .positions()
        .iter()
        .zip(particles.inverse_masses())
        .filter(|(_, w)| **w > 0.0)
        .map(|(p, _)| *p);
    let (mut min, mut max) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in movable.chain(spawn.iter().copied()) {
        min = [min[0].min(p.x), min[1].min(p.z)];
        max = [max[0].max(p.x), max[1].max(p.z)];
    }
    if min[0] > max[0] {
        return MIN_SCENE_RADIUS;
    }
    let diagonal = (max[0] - min[0]).hypot(max[1] - min[1]);
    (diagonal / 4.0).max(MIN_SCENE_RADIUS)
}

/// The entities a client's snapshot of period `round` looks at beyond the
/// radius: a window of [`FAR_SLICE`] entity ids, the next one each period,
/// wrapping around.
pub fn far_slice(entities: usize, round: u32) -> impl Iterator<Item = EntityId> {
    let take = entities.min(FAR_SLICE);
    let start = if entities == 0 {
        0
    } else {
        (round as usize * FAR_SLICE) % entities
    };
    (0..take).map(move |k| ((start + k) % entities) as EntityId)
}

/// Cells across the interest radius.
const CELLS_PER_RADIUS: f64 = 4.0;

/// The present entities of one snapshot by grid cell.
#[derive(Debug)]
pub struct InterestGrid {
    radius: f64,
    origin: [f64; 2],
    cell: f64,
    dims: [usize; 2],
    /// Cell `c`'s entities are `entities[starts[c]..starts[c + 1]]`.
    starts: Vec<u32>,
    entities: Vec<EntityId>,
    /// `entities`' positions, in the same order.
    placed: Vec<DVec3>,
    /// Per entity (by id): its position (NaN when absent).
    positions: Vec<DVec3>,
}

impl InterestGrid {
    /// The grid of `frame`'s entities for `radius` (> 0).
    pub fn new(frame: &Frame, radius: f64) -> Self {
        let n = frame.entities();
        let mut positions = vec![DVec3::NAN; n];
        let (mut min, mut max) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for (e, slot) in positions.iter_mut().enumerate() {
            if let Some(p) = frame.position(e as EntityId) {
                let p = quantize::position_from(p);
                *slot = p;
                min = [min[0].min(p.x), min[1].min(p.z)];
                max = [max[0].max(p.x), max[1].max(p.z)];
            }
        }
        if min[0] > max[0] {
            min = [0.0; 2];
            max = [0.0; 2];
        }
        // At most a few cells per entity: a body flung far away widens the
        // cells (more candidates per query) instead of allocating millions.
        let max_cells = (4 * n + 64) as f64;
        let extent = [max[0] - min[0], max[1] - min[1]];
        let fine = radius / CELLS_PER_RADIUS;
        let mut cell = fine;
        let cells_at =
            |cell: f64| ((extent[0] / cell).floor() + 1.0) * ((extent[1] / cell).floor() + 1.0);
        if cells_at(cell) > max_cells {
            cell = ((extent[0] + radius) * (extent[1] + radius) / max_cells)
                .sqrt()
                .max(fine);
            while cells_at(cell) > max_cells {
                cell *= 1.5;
            }
        }
        let dims = [
            (extent[0] / cell).floor() as usize + 1,
            (extent[1] / cell).floor() as usize + 1,
        ];
        let mut grid = Self {
            radius,
            origin: min,
            cell,
            dims,
            starts: vec![0; dims[0] * dims[1] + 1],
            entities: Vec::new(),
            placed: Vec::new(),
            positions,
        };
        let cells: Vec<u32> = grid
            .positions
            .iter()
            .map(|p| {
                if p.x.is_nan() {
                    u32::MAX
                } else {
                    grid.cell_of(*p) as u32
                }
            })
            .collect();
        for &c in &cells {
            if c != u32::MAX {
                grid.starts[c as usize + 1] += 1;
            }
        }
        for c in 1..grid.starts.len() {
            grid.starts[c] += grid.starts[c - 1];
        }
        let mut next = grid.starts.clone();
        let present = grid.starts[grid.starts.len() - 1] as usize;
        grid.entities = vec![0; present];
        grid.placed = vec![DVec3::ZERO; present];
        for (e, &c) in cells.iter().enumerate() {
            if c != u32::MAX {
                let slot = &mut next[c as usize];
                grid.entities[*slot as usize] = e as EntityId;
                grid.placed[*slot as usize] = grid.positions[e];
                *slot += 1;
            }
        }
        grid
    }

    fn axis_cell(&self, axis: usize, value: f64) -> usize {
        // The cell is the quotient's floor; above 0 that is its truncation
        // (`as`), which costs no call to `floor`.
        let c = (value - self.origin[axis]) / self.cell;
        if c <= 0.0 {
            0
        } else {
            (c as usize).min(self.dims[axis] - 1)
        }
    }

    fn cell_of(&self, p: DVec3) -> usize {
        self.axis_cell(0, p.x) * self.dims[1] + self.axis_cell(1, p.z)
    }

    fn axis_range(&self, axis: usize, centre: f64, half: f64) -> Range<usize> {
        self.axis_cell(axis, centre - half)..self.axis_cell(axis, centre + half) + 1
    }

    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// `e`'s position (NaN when absent).
    pub fn position(&self, e: EntityId) -> DVec3 {
        self.positions[e as usize]
    }

    /// Whether `e` is within the radius of `centre`.
    pub fn is_near(&self, centre: DVec3, e: EntityId) -> bool {
        self.position(e).distance_squared(centre) <= self.radius * self.radius
    }

    /// Calls `each(e, squared distance)` for every entity within the radius
    /// of `centre`, cell by cell: in each row of cells, the run of cells
    /// the disc of the radius reaches in that row.
    pub fn for_each_near(&self, centre: DVec3, each: impl FnMut(EntityId, f64)) {
        let mut runs = Vec::new();
        self.runs(centre, &mut runs);
        self.for_each_near_in(centre, &runs, each);
    }

    /// The candidates of a query at `centre` into `runs` (cleared first):
    /// per row of cells, the range of `entities` in the cells the disc of
    /// the radius reaches. Their total length bounds how many are near
    /// before any distance is measured.
    pub fn runs(&self, centre: DVec3, runs: &mut Vec<Range<u32>>) {
        runs.clear();
        let squared = self.radius * self.radius;
        for x in self.axis_range(0, centre.x, self.radius) {
            // The row's nearest x to the centre bounds how far the disc
            // reaches along z in it (the edge rows' cells extend past the
            // grid, so they are unbounded on their outer side).
            let low = self.origin[0] + x as f64 * self.cell;
            let high = low + self.cell;
            let outer_edge =
                (x == 0 && centre.x < low) || (x + 1 == self.dims[0] && centre.x > high);
            let dx = if outer_edge {
                0.0
            } else {
                (low - centre.x).max(centre.x - high).max(0.0)
            };
            let half = (squared - dx * dx).max(0.0).sqrt();
            let columns = self.axis_range(1, centre.z, half);
            let row = x * self.dims[1];
            runs.push(self.starts[row + columns.start]..self.starts[row + columns.end]);
        }
    }

    /// [`InterestGrid::for_each_near`] over the candidates `runs` of the
    /// same `centre` ([`InterestGrid::runs`]).
    pub fn for_each_near_in(
        &self,
        centre: DVec3,
        runs: &[Range<u32>],
        mut each: impl FnMut(EntityId, f64),
    ) {
        let squared = self.radius * self.radius;
        for run in runs {
            let (from, to) = (run.start as usize, run.end as usize);
            for (&e, p) in self.entities[from..to].iter().zip(&self.placed[from..to]) {
                let d = p.distance_squared(centre);
                if d <= squared {
                    each(e, d);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::snapshot::SnapshotLayout;
    use quiver_physics::{ParticleDesc, WorldSettings};

    /// 400 free particles on a 20 × 20 lattice 1 m apart around the origin.
    fn lattice() -> Frame {
        let mut world = World::new(WorldSettings::default(), 1.0 / 60.0).expect("a world");
        for i in 0..400u32 {
            let x = f64::from(i % 20) - 10.0;
            let z = f64::from(i / 20) - 10.0;
            world
                .add_particle(ParticleDesc::new(DVec3::new(x, 0.5, z), 1.0))
                .expect("a particle");
        }
        SnapshotLayout::of(&world).capture(&world, 0, 0, None)
    }

    #[test]
    fn near_finds_exactly_what_is_within_the_radius() {
        let frame = lattice();
        // Inside, on cell edges, at the lattice's corner and beyond its edges.
        for (radius, x, z) in [
            (3.0, 0.2, -0.3),
            (3.0, 0.0, 0.0),
            (2.5, 0.75, 0.75),
            (3.0, -10.0, -10.0),
            (4.0, 9.9, -12.5),
            (3.0, 14.0, 2.0),
            (7.3, -3.1, 6.6),
        ] {
            let grid = InterestGrid::new(&frame, radius);
            let centre = DVec3::new(x, 0.5, z);
            let mut near = Vec::new();
            grid.for_each_near(centre, |e, _| near.push(e));
            near.sort_unstable();
            let expected: Vec<EntityId> = (0..400)
                .filter(|&e| {
                    frame
                        .position(e)
                        .is_some_and(|p| quantize::position_from(p).distance(centre) <= radius)
                })
                .collect();
            assert_eq!(near, expected, "radius {radius} at ({x}, {z})");
            assert!(near.iter().all(|&e| grid.is_near(centre, e)));
        }
    }

    #[test]
    fn the_far_slices_cover_every_entity_once_per_round() {
        let mut seen = vec![0; 400];
        // 400 entities in windows of 32: every entity within 13 snapshots.
        for seq in 0..400 / FAR_SLICE as u32 + 1 {
            for e in far_slice(400, seq) {
                seen[e as usize] += 1;
            }
        }
        assert!(seen.iter().all(|&n| n >= 1), "{seen:?}");
        // A world smaller than a slice is looked at whole, every snapshot.
        let mut small: Vec<EntityId> = far_slice(5, 7).collect();
        small.sort_unstable();
        assert_eq!(small, vec![0, 1, 2, 3, 4]);
    }

    /// The arena's cells are the playground's (`scene/tests/arena.rs`); its
    /// typed radius is the one the playground derives, so that each of its
    /// players sees what a playground player sees.
    #[test]
    fn the_arena_has_the_radius_the_playground_derives() {
        let radius = |name: &str| {
            let scene = quiver_scene::library::load_scene(name).expect("a built-in scene");
            let spawn = scene.avatar().map(|a| a.spawn.clone()).unwrap_or_default();
            let derived = scene_radius(&scene.build().expect("it builds"), &spawn);
            (scene.interest_radius(), derived)
        };
        let (playground, derived) = radius("playground");
        assert_eq!(playground, None, "the playground derives its radius");
        let (arena, _) = radius("arena-10k");
        assert_eq!(arena, Some(derived), "the playground derives {derived} m");
    }

    #[test]
    fn a_body_flung_far_away_keeps_the_grid_small() {
        let mut world = World::new(WorldSettings::default(), 1.0 / 60.0).expect("a world");
        for x in [0.0, 1.0, 2.0, 50_000.0] {
            world
                .add_particle(ParticleDesc::new(DVec3::new(x, 0.5, x), 1.0))
                .expect("a particle");
        }
        let frame = SnapshotLayout::of(&world).capture(&world, 0, 0, None);
        let grid = InterestGrid::new(&frame, 2.5);
        assert!(
            grid.starts.len() <= 4 * 4 + 64 + 1,
            "{} cells",
            grid.starts.len()
        );
        let mut near = Vec::new();
        grid.for_each_near(DVec3::new(0.0, 0.5, 0.0), |e, _| near.push(e));
        near.sort_unstable();
        assert_eq!(near, vec![0, 1]);
    }
}
