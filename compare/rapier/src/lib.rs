//! What both comparisons build alike in rapier: Quiver's vectors as rapier's,
//! and `quiver_physics::builders::open_box` (a floor and four walls) as a
//! fixed body with a floor half-space and the same four wall cuboids.

use quiver_physics::DVec3;
use rapier3d::na::Unit;
use rapier3d::prelude::*;

/// The wall thickness of `quiver_physics::builders::open_box`.
pub const WALL_THICKNESS: f64 = 0.1;

pub fn vector(v: DVec3) -> Vector {
    Vector::new(v.x as Real, v.y as Real, v.z as Real)
}

/// Inserts the open box enclosing `[-half_width, half_width]` in x and z,
/// its walls `wall_height` tall, every face with `friction`.
pub fn open_box(world: &mut PhysicsWorld, half_width: f64, wall_height: f64, friction: f64) {
    let friction = friction as Real;
    let ground = world.insert_body(RigidBodyBuilder::fixed());
    world.insert_collider(
        ColliderBuilder::halfspace(Unit::new_unchecked(Vector::Y)).friction(friction),
        Some(ground),
    );
    let (half, t, h) = (half_width, WALL_THICKNESS, wall_height / 2.0);
    for (center, extents) in [
        (
            DVec3::new(half + t, h, 0.0),
            DVec3::new(t, h, half + 2.0 * t),
        ),
        (
            DVec3::new(-half - t, h, 0.0),
            DVec3::new(t, h, half + 2.0 * t),
        ),
        (
            DVec3::new(0.0, h, half + t),
            DVec3::new(half + 2.0 * t, h, t),
        ),
        (
            DVec3::new(0.0, h, -half - t),
            DVec3::new(half + 2.0 * t, h, t),
        ),
    ] {
        let e = vector(extents);
        world.insert_collider(
            ColliderBuilder::cuboid(e.x, e.y, e.z)
                .translation(vector(center))
                .friction(friction),
            Some(ground),
        );
    }
}
