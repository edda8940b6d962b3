//! Many rigid boxes at once: a pyramid (the classic stacking test: every box
//! rests on two below it), a grid of tumbling cubes (the scene of Glenn
//! Fiedler's snapshot-compression articles) and a pile of cubes poured into an
//! open box at random orientations.

use glam::{DQuat, DVec3};

use super::{Jitter, check_count, name_body};
use crate::bodies::BodyId;
use crate::error::{PhysicsError, finite_vec, in_range};
use crate::material::Material;
use crate::world::World;

/// A 2D pyramid of cubes in the x–y plane: `levels` boxes in the bottom row,
/// one fewer in each row above, each box centred over the gap between two below.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PyramidDesc {
    /// The centre of the bottom row's bottom faces.
    pub base: DVec3,
    pub levels: usize,
    /// Edge length of each cube (m).
    pub size: f64,
    /// Horizontal gap between neighbours of a row (m).
    pub gap: f64,
    /// Mass of each cube (kg).
    pub mass: f64,
    pub material: Material,
}

impl PyramidDesc {
    /// `levels` rows of 1 kg cubes of edge `size`, `gap` apart in a row, with
    /// the bottom row's bottom faces centred on `base`.
    pub fn new(base: DVec3, levels: usize, size: f64, gap: f64) -> Self {
        Self {
            base,
            levels,
            size,
            gap,
            mass: 1.0,
            material: Material::default(),
        }
    }
}

/// Builds a pyramid; returns the boxes from the bottom row up, left to right.
/// With a `name`, box `k` is called `name[k]`.
pub fn pyramid(
    world: &mut World,
    desc: &PyramidDesc,
    name: Option<&str>,
) -> Result<Vec<BodyId>, PhysicsError> {
    finite_vec("pyramid base", desc.base)?;
    check_count("pyramid levels", desc.levels, (1, 200), "1 to 200")?;
    in_range(
        "pyramid box size",
        desc.size,
        1.0e-3,
        1.0e3,
        "1e-3 to 1e3 m",
    )?;
    in_range("pyramid gap", desc.gap, 0.0, 1.0e3, "0 to 1e3 m")?;
    let pitch = desc.size + desc.gap;
    let half = DVec3::splat(desc.size / 2.0);
    let mut boxes = Vec::new();
    for row in 0..desc.levels {
        let n = desc.levels - row;
        for i in 0..n {
            let x = (i as f64 - (n - 1) as f64 / 2.0) * pitch;
            let y = desc.size * (row as f64 + 0.5);
            let centre = desc.base + DVec3::new(x, y, 0.0);
            let id = world.add_box(centre, half, DQuat::IDENTITY, desc.mass, desc.material)?;
            name_body(world, id, name.map(|n| format!("{n}[{}]", boxes.len())));
            boxes.push(id);
        }
    }
    Ok(boxes)
}

/// `count` cubes in a square grid above `centre`, each turned by a random
/// rotation of up to `max_tilt` (from `seed`, the same on every machine) so
/// they land on an edge or corner and tumble.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CubesDesc {
    /// The centre of the grid, on the ground.
    pub centre: DVec3,
    pub count: usize,
    /// Edge length of each cube (m).
    pub size: f64,
    /// Distance between the centres of neighbours (m), at least `size × √3`
    /// so that no two rotated cubes start overlapping.
    pub spacing: f64,
    /// Height of the cubes' centres above `centre` (m).
    pub height: f64,
    /// Largest initial rotation (radians).
    pub max_tilt: f64,
    pub seed: u64,
    /// Mass of each cube (kg).
    pub mass: f64,
    pub material: Material,
}

/// Builds the cubes; returns them row by row. With a `name`, cube `k` is `name[k]`.
pub fn cubes(
    world: &mut World,
    desc: &CubesDesc,
    name: Option<&str>,
) -> Result<Vec<BodyId>, PhysicsError> {
    finite_vec("cubes centre", desc.centre)?;
    check_count("cube count", desc.count, (1, 1 << 20), "1 to 1048576")?;
    in_range("cube size", desc.size, 1.0e-3, 1.0e3, "1e-3 to 1e3 m")?;
    in_range(
        "cube spacing",
        desc.spacing,
        desc.size * 3f64.sqrt(),
        1.0e4,
        "at least size × √3 (rotated cubes must not overlap), at most 1e4 m",
    )?;
    in_range("cube height", desc.height, 0.0, 1.0e5, "0 to 1e5 m")?;
    in_range(
        "cube tilt",
        desc.max_tilt,
        0.0,
        std::f64::consts::PI,
        "0 to 180 degrees",
    )?;
    let columns = (desc.count as f64).sqrt().ceil() as usize;
    let rows = desc.count.div_ceil(columns);
    let half = DVec3::splat(desc.size / 2.0);
    let mut jitter = Jitter::new(desc.seed);
    let mut boxes = Vec::with_capacity(desc.count);
    for k in 0..desc.count {
        let (i, j) = (k % columns, k / columns);
        let offset = DVec3::new(
            (i as f64 - (columns - 1) as f64 / 2.0) * desc.spacing,
            desc.height,
            (j as f64 - (rows - 1) as f64 / 2.0) * desc.spacing,
        );
        let axis = DVec3::new(jitter.next(), jitter.next(), jitter.next()).normalize_or(DVec3::X);
        let angle = 2.0 * jitter.next() * desc.max_tilt;
        let rotation = DQuat::from_axis_angle(axis, angle);
        let id = world.add_box(
            desc.centre + offset,
            half,
            rotation,
            desc.mass,
            desc.material,
        )?;
        name_body(world, id, name.map(|n| format!("{n}[{k}]")));
        boxes.push(id);
    }
    Ok(boxes)
}

/// Cubes poured into an open box: `count` cubes at random orientations (from
/// `seed`) in a jittered lattice of layers above the floor, inside the box's
/// walls, falling onto each other at every angle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoxPileDesc {
    pub count: usize,
    /// Edge length of each cube (m).
    pub size: f64,
    /// Mass of each cube (kg).
    pub mass: f64,
    /// The box encloses `[-half_width, half_width]` in x and z, centred on the origin.
    pub half_width: f64,
    pub wall_height: f64,
    pub seed: u64,
    pub material: Material,
}

/// Builds the open box and the cubes; returns the cubes, lowest layer first.
/// With a `name`, cube `k` is `name[k]`.
pub fn box_pile(
    world: &mut World,
    desc: &BoxPileDesc,
    name: Option<&str>,
) -> Result<Vec<BodyId>, PhysicsError> {
    check_count("box pile count", desc.count, (1, 1 << 20), "1 to 1048576")?;
    in_range("box pile size", desc.size, 1.0e-3, 1.0e3, "1e-3 to 1e3 m")?;
    in_range(
        "box pile wall height",
        desc.wall_height,
        1.0e-3,
        1.0e5,
        "1e-3 to 1e5 m",
    )?;
    // A turned cube needs a sphere of its half diagonal, and a little more.
    let pitch = desc.size * 3f64.sqrt() * 1.05;
    let per_row = ((2.0 * desc.half_width - desc.size * 0.2) / pitch).floor() as usize;
    if per_row == 0 {
        return Err(PhysicsError::InvalidConstraint {
            kind: "box pile",
            reason: format!(
                "the box ({} m wide) is narrower than one turned cube ({pitch} m)",
                2.0 * desc.half_width
            ),
        });
    }
    super::open_box(world, desc.half_width, desc.wall_height, desc.material)?;
    let mut jitter = Jitter::new(desc.seed);
    let half = DVec3::splat(desc.size / 2.0);
    let mut boxes = Vec::with_capacity(desc.count);
    for k in 0..desc.count {
        let layer = k / (per_row * per_row);
        let (i, j) = (
            (k % (per_row * per_row)) % per_row,
            (k % (per_row * per_row)) / per_row,
        );
        let across = |i: usize| (i as f64 - (per_row - 1) as f64 / 2.0) * pitch;
        let wobble = DVec3::new(jitter.next(), jitter.next(), jitter.next()) * (0.04 * desc.size);
        let centre = DVec3::new(across(i), pitch * (layer as f64 + 0.75), across(j)) + wobble;
        let axis = DVec3::new(jitter.next(), jitter.next(), jitter.next()).normalize_or(DVec3::X);
        let rotation = DQuat::from_axis_angle(axis, (jitter.next() + 0.5) * std::f64::consts::TAU);
        let id = world.add_box(centre, half, rotation, desc.mass, desc.material)?;
        name_body(world, id, name.map(|n| format!("{n}[{k}]")));
        boxes.push(id);
    }
    Ok(boxes)
}
