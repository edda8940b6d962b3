//! Cloth: a grid of particles with structural (row and column neighbours),
//! shear (diagonals) and bend (every other particle along a row or column)
//! distance constraints. Shear rods stop each cell collapsing into a rhombus.
//! Bend rods are hard: on a flat sheet they forbid folding along its rows and
//! columns altogether (cardboard, not cloth), so they are off by default.

use glam::DVec3;

use super::{Built, check_count, check_mass, name_body};
use crate::bodies::BodyKind;
use crate::error::{PhysicsError, finite_vec, in_range};
use crate::particles::{ParticleDesc, ParticleId};
use crate::world::World;

/// Which particles of a cloth are immovable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClothPin {
    None,
    /// The two ends of the first row.
    Corners,
    /// The whole first row (a flag on its pole, a curtain on its rail).
    Edge,
}

/// A cloth: particle `(i, j)` (column `i`, row `j`) starts at
/// `origin + i · spacing · along + j · spacing · across`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClothDesc {
    pub origin: DVec3,
    /// Particles per row (along `along`).
    pub columns: usize,
    /// Rows (along `across`).
    pub rows: usize,
    pub spacing: f64,
    /// Direction of a row; normalised.
    pub along: DVec3,
    /// Direction from one row to the next; normalised.
    pub across: DVec3,
    /// Total mass of the movable particles (kg).
    pub mass: f64,
    pub particle_radius: f64,
    pub shear: bool,
    pub bend: bool,
    pub pin: ClothPin,
}

impl ClothDesc {
    /// A horizontal cloth in the x–z plane with shear rods, no bend rods, unpinned.
    pub fn new(origin: DVec3, columns: usize, rows: usize, spacing: f64, mass: f64) -> Self {
        Self {
            origin,
            columns,
            rows,
            spacing,
            along: DVec3::X,
            across: DVec3::Z,
            mass,
            particle_radius: 0.0,
            shear: true,
            bend: false,
            pin: ClothPin::None,
        }
    }
}

/// Builds a cloth and registers it as a `Cloth` body; particles row by row.
pub fn cloth_body(
    world: &mut World,
    desc: &ClothDesc,
    name: Option<String>,
) -> Result<Built, PhysicsError> {
    finite_vec("cloth origin", desc.origin)?;
    check_count("cloth columns", desc.columns, (2, 4096), "2 to 4096")?;
    check_count("cloth rows", desc.rows, (2, 4096), "2 to 4096")?;
    in_range(
        "cloth spacing",
        desc.spacing,
        1.0e-6,
        1.0e6,
        "1e-6 to 1e6 m",
    )?;
    check_mass(desc.mass)?;
    let along = finite_vec("cloth direction", desc.along)?.normalize_or_zero();
    let across = finite_vec("cloth direction", desc.across)?.normalize_or_zero();
    if along.cross(across).length() < 1.0e-6 {
        return Err(PhysicsError::InvalidConstraint {
            kind: "cloth",
            reason: "the row and column directions must be non-zero and not parallel".into(),
        });
    }
    let (w, h) = (desc.columns, desc.rows);
    let pinned = |i: usize, j: usize| match desc.pin {
        ClothPin::None => false,
        ClothPin::Corners => j == 0 && (i == 0 || i == w - 1),
        ClothPin::Edge => j == 0,
    };
    let movable = (0..w * h).filter(|k| !pinned(k % w, k / w)).count().max(1);
    let each = desc.mass / movable as f64;
    let mut ids = Vec::with_capacity(w * h);
    for j in 0..h {
        for i in 0..w {
            let offset = (along * i as f64 + across * j as f64) * desc.spacing;
            let mass = if pinned(i, j) { 0.0 } else { each };
            let particle =
                ParticleDesc::new(desc.origin + offset, mass).with_radius(desc.particle_radius);
            ids.push(world.add_particle(particle)?);
        }
    }
    link_grid(world, &ids, w, h, desc.shear, desc.bend)?;
    let body = world.add_body(BodyKind::Cloth, &ids, None)?;
    name_body(world, body, name);
    Ok(Built {
        body,
        particles: ids,
    })
}

/// The cloth's rods over a `w × h` grid of `ids` (row by row).
fn link_grid(
    world: &mut World,
    ids: &[ParticleId],
    w: usize,
    h: usize,
    shear: bool,
    bend: bool,
) -> Result<(), PhysicsError> {
    let at = |i: usize, j: usize| ids[j * w + i];
    for j in 0..h {
        for i in 0..w {
            if i + 1 < w {
                world.add_distance(at(i, j), at(i + 1, j), None)?;
            }
            if j + 1 < h {
                world.add_distance(at(i, j), at(i, j + 1), None)?;
            }
            if shear && i + 1 < w && j + 1 < h {
                world.add_distance(at(i, j), at(i + 1, j + 1), None)?;
                world.add_distance(at(i + 1, j), at(i, j + 1), None)?;
            }
            if bend && i + 2 < w {
                world.add_distance(at(i, j), at(i + 2, j), None)?;
            }
            if bend && j + 2 < h {
                world.add_distance(at(i, j), at(i, j + 2), None)?;
            }
        }
    }
    Ok(())
}

/// A `width × height` grid of particles in the x-z plane at height `origin.y`,
/// `spacing` apart, with structural (horizontal, vertical) and, when `shear`,
/// diagonal distance constraints; `mass` per particle. Returns the particles
/// row by row. No bend rods: the benchmarks' cloth, kept as the yardstick
/// their figures are measured on.
pub fn cloth(
    world: &mut World,
    origin: DVec3,
    width: usize,
    height: usize,
    spacing: f64,
    mass: f64,
    shear: bool,
) -> Result<Vec<ParticleId>, PhysicsError> {
    let desc = ClothDesc {
        shear,
        bend: false,
        ..ClothDesc::new(
            origin,
            width,
            height,
            spacing,
            mass * (width * height) as f64,
        )
    };
    Ok(cloth_body(world, &desc, None)?.particles)
}
