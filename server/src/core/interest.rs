//! Interest management for many players: which entities are near a client's
//! avatar, found in a grid built once per snapshot, so a client's priority
//! accumulators visit only what is near it plus a rotating slice of the rest
//! (each entity beyond the radius is looked at every [`FAR_PERIOD`]
//! snapshots), not the whole world.

use quiver_physics::DVec3;
use quiver_protocol::datagram::SnapshotBody;
use quiver_protocol::snapshot::quantize;

use super::priority::Pick;

/// Snapshots between two looks at an entity beyond the interest radius.
pub const FAR_PERIOD: u64 = 50;

/// The entities of one snapshot by grid cell (cells as wide as the radius).
#[derive(Debug)]
pub struct InterestGrid {
    radius: f64,
    /// (cell, entity), sorted by cell.
    cells: Vec<(u64, Pick)>,
    positions: Vec<DVec3>,
    /// This snapshot's slice of all entities, looked at by every client.
    slice: Vec<Pick>,
}

fn cell_of(position: DVec3, radius: f64) -> [i64; 3] {
    let c = (position / radius).floor();
    [c.x as i64, c.y as i64, c.z as i64]
}

/// 21 bits per axis, wrapping: distinct cells may share a key only 2^21
/// cells apart, and every candidate is checked by distance anyway.
fn key(cell: [i64; 3]) -> u64 {
    let part = |v: i64| (v as u64) & 0x1f_ffff;
    (part(cell[0]) << 42) | (part(cell[1]) << 21) | part(cell[2])
}

impl InterestGrid {
    /// The grid of `state` for `radius` (> 0) and the slice of snapshot
    /// number `sequence`.
    pub fn new(state: &SnapshotBody, radius: f64, sequence: u64) -> Self {
        let picks = (0..state.bodies.len())
            .map(|i| (Pick::Body(i), state.bodies[i].id, state.bodies[i].position))
            .chain((0..state.particles.len()).map(|i| {
                (
                    Pick::Particle(i),
                    state.particles[i].index,
                    state.particles[i].position,
                )
            }));
        let phase = sequence % FAR_PERIOD;
        let mut cells = Vec::new();
        let mut positions = Vec::new();
        let mut slice = Vec::new();
        for (pick, entity_key, position) in picks {
            let position = quantize::position_from(position);
            cells.push((key(cell_of(position, radius)), pick));
            positions.push(position);
            if u64::from(entity_key) % FAR_PERIOD == phase {
                slice.push(pick);
            }
        }
        // Positions are indexed like the picks: bodies, then particles.
        let bodies = state.bodies.len();
        cells.sort_unstable_by_key(|(cell, pick)| (*cell, pick.order(bodies)));
        Self {
            radius,
            cells,
            positions,
            slice,
        }
    }

    fn position(&self, pick: Pick, bodies: usize) -> DVec3 {
        self.positions[pick.order(bodies)]
    }

    /// Every entity within the radius of `centre`.
    pub fn near(&self, centre: DVec3, bodies: usize) -> Vec<Pick> {
        let home = cell_of(centre, self.radius);
        let squared = self.radius * self.radius;
        let mut found = Vec::new();
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let k = key([home[0] + dx, home[1] + dy, home[2] + dz]);
                    let from = self.cells.partition_point(|(c, _)| *c < k);
                    for &(c, pick) in &self.cells[from..] {
                        if c != k {
                            break;
                        }
                        if self.position(pick, bodies).distance_squared(centre) <= squared {
                            found.push(pick);
                        }
                    }
                }
            }
        }
        found.sort_unstable_by_key(|p| p.order(bodies));
        found.dedup_by_key(|p| p.order(bodies));
        found
    }

    /// This snapshot's slice of the whole world.
    pub fn slice(&self) -> &[Pick] {
        &self.slice
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quiver_protocol::datagram::ParticleState;

    #[test]
    fn near_finds_exactly_what_is_within_the_radius() {
        let state = SnapshotBody {
            bodies: Vec::new(),
            particles: (0..400u32)
                .map(|i| {
                    let x = f64::from(i % 20) - 10.0;
                    let z = f64::from(i / 20) - 10.0;
                    ParticleState::new(i, DVec3::new(x, 0.5, z), DVec3::ZERO)
                })
                .collect(),
        };
        let grid = InterestGrid::new(&state, 3.0, 0);
        let centre = DVec3::new(0.2, 0.5, -0.3);
        let near = grid.near(centre, 0);
        let expected: Vec<usize> = state
            .particles
            .iter()
            .enumerate()
            .filter(|(_, p)| quantize::position_from(p.position).distance(centre) <= 3.0)
            .map(|(i, _)| i)
            .collect();
        let got: Vec<usize> = near.iter().map(|p| p.order(0)).collect();
        assert_eq!(got, expected);
        // Every entity is in exactly one of the FAR_PERIOD slices.
        let total: usize = (0..FAR_PERIOD)
            .map(|s| InterestGrid::new(&state, 3.0, s).slice().len())
            .sum();
        assert_eq!(total, 400);
    }
}
