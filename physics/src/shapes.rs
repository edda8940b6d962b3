//! Static collider shapes: signed distance, outward normal and a swept test.
//!
//! A particle of radius `r` touches a shape when its signed distance `s < r`;
//! the minimal displacement that separates it is `(r - s) n` along the outward
//! normal `n` at the nearest surface point (the half-space rule of the seed,
//! generalised to any convex shape by its local tangent plane).

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::error::{PhysicsError, finite, finite_vec};
use crate::math::normalize_or;

/// Static geometry.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Shape {
    /// The half-space `(p - point)·normal >= 0`; `normal` is unit.
    HalfSpace {
        point: DVec3,
        normal: DVec3,
    },
    /// A box: `center`, `rotation` (unit quaternion; identity for axis-aligned),
    /// `half_extents` along its local axes.
    Box {
        center: DVec3,
        rotation: DQuat,
        half_extents: DVec3,
    },
    /// All points within `radius` of the segment `a`–`b`.
    Capsule {
        a: DVec3,
        b: DVec3,
        radius: f64,
    },
    Sphere {
        center: DVec3,
        radius: f64,
    },
}

impl Shape {
    /// Validates and normalises (unit normal, unit quaternion).
    pub fn validated(self) -> Result<Shape, PhysicsError> {
        let invalid = |reason: &str| PhysicsError::InvalidConstraint {
            kind: "collider",
            reason: reason.to_string(),
        };
        Ok(match self {
            Shape::HalfSpace { point, normal } => {
                finite_vec("collider point", point)?;
                finite_vec("collider normal", normal)?;
                if !(normal.length() > 1.0e-9) {
                    return Err(invalid("plane normal has zero length"));
                }
                Shape::HalfSpace {
                    point,
                    normal: normal.normalize(),
                }
            }
            Shape::Box {
                center,
                rotation,
                half_extents,
            } => {
                finite_vec("box center", center)?;
                finite_vec("box half extents", half_extents)?;
                for v in rotation.to_array() {
                    finite("box rotation", v)?;
                }
                if !(half_extents.min_element() > 0.0) {
                    return Err(invalid("box half extents must be positive"));
                }
                if !(rotation.length() > 1.0e-9) {
                    return Err(invalid("box rotation quaternion has zero length"));
                }
                Shape::Box {
                    center,
                    rotation: rotation.normalize(),
                    half_extents,
                }
            }
            Shape::Capsule { a, b, radius } => {
                finite_vec("capsule end", a)?;
                finite_vec("capsule end", b)?;
                finite("capsule radius", radius)?;
                if !(radius > 0.0) {
                    return Err(invalid("capsule radius must be positive"));
                }
                Shape::Capsule { a, b, radius }
            }
            Shape::Sphere { center, radius } => {
                finite_vec("sphere center", center)?;
                finite("sphere radius", radius)?;
                if !(radius > 0.0) {
                    return Err(invalid("sphere radius must be positive"));
                }
                Shape::Sphere { center, radius }
            }
        })
    }

    /// Signed distance from `p` to the surface (negative inside) and the outward
    /// unit normal of the nearest surface point.
    pub fn distance(&self, p: DVec3) -> (f64, DVec3) {
        match *self {
            Shape::HalfSpace { point, normal } => ((p - point).dot(normal), normal),
            Shape::Sphere { center, radius } => {
                let d = p - center;
                (d.length() - radius, normalize_or(d, DVec3::Y))
            }
            Shape::Capsule { a, b, radius } => {
                let closest = closest_on_segment(a, b, p);
                let d = p - closest;
                let fallback = normalize_or(b - a, DVec3::X).any_orthonormal_vector();
                (d.length() - radius, normalize_or(d, fallback))
            }
            Shape::Box {
                center,
                rotation,
                half_extents,
            } => {
                let local = rotation.inverse() * (p - center);
                let q = local.abs() - half_extents;
                if q.max_element() > 0.0 {
                    let outside = q.max(DVec3::ZERO);
                    let n = outside * local.signum();
                    (outside.length(), rotation * normalize_or(n, DVec3::Y))
                } else {
                    // Inside: leave through the nearest face.
                    let axis = if q.x >= q.y && q.x >= q.z {
                        DVec3::X * local.x.signum()
                    } else if q.y >= q.z {
                        DVec3::Y * local.y.signum()
                    } else {
                        DVec3::Z * local.z.signum()
                    };
                    (q.max_element(), rotation * axis)
                }
            }
        }
    }

    /// A conservative bound: the shape's axis-aligned box (half-spaces: none).
    pub fn bounds(&self) -> Option<(DVec3, DVec3)> {
        match *self {
            Shape::HalfSpace { .. } => None,
            Shape::Sphere { center, radius } => Some((center - radius, center + radius)),
            Shape::Capsule { a, b, radius } => Some((a.min(b) - radius, a.max(b) + radius)),
            Shape::Box {
                center,
                rotation,
                half_extents,
            } => {
                let m = glam::DMat3::from_quat(rotation);
                let extent = m.x_axis.abs() * half_extents.x
                    + m.y_axis.abs() * half_extents.y
                    + m.z_axis.abs() * half_extents.z;
                Some((center - extent, center + extent))
            }
        }
    }

    /// The first time `t` in `[0, 1]` at which a sphere of `radius` moving from
    /// `from` to `to` touches the shape, if it starts outside and does.
    /// Exact for half-spaces and spheres; boxes and capsules are swept as the
    /// shape grown by `radius` (a box's corners grown square: conservative).
    pub fn sweep(&self, from: DVec3, to: DVec3, radius: f64) -> Option<f64> {
        if self.distance(from).0 < radius {
            return None; // already touching: the contact handles it
        }
        let motion = to - from;
        match *self {
            Shape::HalfSpace { point, normal } => {
                let start = (from - point).dot(normal) - radius;
                let end = (to - point).dot(normal) - radius;
                (end < 0.0).then(|| start / (start - end))
            }
            Shape::Sphere { center, radius: r } => ray_sphere(from, motion, center, r + radius),
            Shape::Capsule { radius: r, .. } => {
                // Conservative: march the segment in steps of half the grown radius.
                march(self, from, motion, radius, (r + radius) * 0.5)
            }
            Shape::Box {
                center,
                rotation,
                half_extents,
            } => {
                let inverse = rotation.inverse();
                let origin = inverse * (from - center);
                let direction = inverse * motion;
                ray_box(origin, direction, half_extents + DVec3::splat(radius))
            }
        }
    }
}

/// The point of segment `a`–`b` nearest `p`.
pub fn closest_on_segment(a: DVec3, b: DVec3, p: DVec3) -> DVec3 {
    let ab = b - a;
    let length2 = ab.length_squared();
    if length2 <= 0.0 {
        return a;
    }
    a + ab * ((p - a).dot(ab) / length2).clamp(0.0, 1.0)
}

fn ray_sphere(origin: DVec3, motion: DVec3, center: DVec3, radius: f64) -> Option<f64> {
    let m = origin - center;
    let a = motion.length_squared();
    if a <= 0.0 {
        return None;
    }
    let b = m.dot(motion);
    let c = m.length_squared() - radius * radius;
    let discriminant = b * b - a * c;
    if discriminant < 0.0 {
        return None;
    }
    let t = (-b - discriminant.sqrt()) / a;
    (0.0..=1.0).contains(&t).then_some(t)
}

/// Slab test of a segment against an axis-aligned box at the origin.
fn ray_box(origin: DVec3, motion: DVec3, half: DVec3) -> Option<f64> {
    let (mut t_enter, mut t_exit) = (0.0f64, 1.0f64);
    for axis in 0..3 {
        let (o, d, h) = (origin[axis], motion[axis], half[axis]);
        if d.abs() < 1.0e-300 {
            if o.abs() > h {
                return None;
            }
            continue;
        }
        let (t0, t1) = ((-h - o) / d, (h - o) / d);
        let (near, far) = if t0 < t1 { (t0, t1) } else { (t1, t0) };
        t_enter = t_enter.max(near);
        t_exit = t_exit.min(far);
        if t_enter > t_exit {
            return None;
        }
    }
    Some(t_enter)
}

fn march(shape: &Shape, from: DVec3, motion: DVec3, radius: f64, step: f64) -> Option<f64> {
    let length = motion.length();
    let steps = ((length / step.max(1.0e-6)).ceil() as usize).clamp(1, 4096);
    (1..=steps)
        .map(|k| k as f64 / steps as f64)
        .find(|&t| shape.distance(from + motion * t).0 < radius)
        .map(|t| (t - 1.0 / steps as f64).max(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_distance_inside_and_outside() {
        let b = Shape::Box {
            center: DVec3::ZERO,
            rotation: DQuat::IDENTITY,
            half_extents: DVec3::new(1.0, 2.0, 3.0),
        };
        let (d, n) = b.distance(DVec3::new(3.0, 0.0, 0.0));
        assert!((d - 2.0).abs() < 1e-12 && n == DVec3::X);
        let (d, n) = b.distance(DVec3::new(0.0, 1.5, 0.0));
        assert!((d + 0.5).abs() < 1e-12 && n == DVec3::Y, "{d} {n}");
    }

    #[test]
    fn fast_sphere_sweep_hits_a_thin_wall() {
        let wall = Shape::Box {
            center: DVec3::ZERO,
            rotation: DQuat::IDENTITY,
            half_extents: DVec3::new(0.05, 5.0, 5.0),
        };
        // 200 m/s for 1/60 s: 3.33 m in one step, straight through the wall.
        let t = wall
            .sweep(DVec3::new(-2.0, 0.0, 0.0), DVec3::new(1.33, 0.0, 0.0), 0.05)
            .expect("the sweep sees the wall");
        let contact = -2.0 + 3.33 * t;
        assert!((contact + 0.1).abs() < 1e-9, "{contact}");
    }

    #[test]
    fn capsule_sweep_is_conservative() {
        let capsule = Shape::Capsule {
            a: DVec3::new(0.0, -1.0, 0.0),
            b: DVec3::new(0.0, 1.0, 0.0),
            radius: 0.1,
        };
        let t = capsule
            .sweep(DVec3::new(-5.0, 0.0, 0.0), DVec3::new(5.0, 0.0, 0.0), 0.1)
            .expect("hits");
        let x = -5.0 + 10.0 * t;
        assert!(x < -0.2 + 1e-9 && x > -0.4, "{x}");
    }
}
