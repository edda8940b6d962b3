//! How deep two oriented boxes overlap, from their poses alone: the smallest
//! overlap of their projections over the fifteen axes of the separating-axis
//! test (face normals of each, cross products of their edges). A measure for
//! tests and tools, apart from the narrow phase (which works on particles,
//! `collision/polytope.rs`), so it can check it.

use glam::DVec3;

use super::Pose;

/// The overlap depth of box `a` (half extents `half_a`) and box `b` (m): 0
/// when some axis separates them, else the least overlap of their projections.
pub fn box_overlap(a: &Pose, half_a: DVec3, b: &Pose, half_b: DVec3) -> f64 {
    let axes_of = |pose: &Pose| {
        [
            pose.orientation * DVec3::X,
            pose.orientation * DVec3::Y,
            pose.orientation * DVec3::Z,
        ]
    };
    let (ua, ub) = (axes_of(a), axes_of(b));
    let radius = |axes: &[DVec3; 3], half: DVec3, n: DVec3| {
        axes[0].dot(n).abs() * half.x
            + axes[1].dot(n).abs() * half.y
            + axes[2].dot(n).abs() * half.z
    };
    let between = b.position - a.position;
    let overlap = |n: DVec3| radius(&ua, half_a, n) + radius(&ub, half_b, n) - between.dot(n).abs();
    let mut least = f64::INFINITY;
    for n in ua.iter().chain(&ub) {
        least = least.min(overlap(*n));
    }
    for u in ua {
        for v in ub {
            let c = u.cross(v);
            if c.length() > 1e-9 {
                least = least.min(overlap(c.normalize()));
            }
        }
    }
    least.max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    #[test]
    fn overlap_of_boxes_apart_touching_and_crossed() {
        let at = |x: f64, y: f64, rotation: DQuat| Pose {
            position: DVec3::new(x, y, 0.0),
            orientation: rotation,
        };
        let half = DVec3::splat(0.5);
        let id = DQuat::IDENTITY;
        assert_eq!(
            box_overlap(&at(0.0, 0.0, id), half, &at(0.0, 1.1, id), half),
            0.0
        );
        let o = box_overlap(&at(0.0, 0.0, id), half, &at(0.0, 0.9, id), half);
        assert!((o - 0.1).abs() < 1e-12, "{o}");
        // Turned 45° about x and about y: edges cross; a 1 m gap between
        // centres is 1/√2 + 1/√2 - 1 = 0.414 m of overlap along y.
        let ex = DQuat::from_rotation_x(std::f64::consts::FRAC_PI_4);
        let ey = DQuat::from_rotation_z(std::f64::consts::FRAC_PI_4);
        let o = box_overlap(&at(0.0, 0.0, ex), half, &at(0.0, 1.0, ey), half);
        assert!((o - (2f64.sqrt() - 1.0)).abs() < 1e-9, "{o}");
    }
}
