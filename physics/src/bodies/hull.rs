//! Convex hull of a small point set (the particles of one rigid body), by
//! testing every triple: O(n⁴), fine for the tens of points a body has, and
//! exact and deterministic. Coplanar faces come out as several triangles.

use glam::DVec3;

use super::Face;

/// Largest point set accepted (a hull of more points is a scene error).
pub const MAX_HULL_POINTS: usize = 64;

/// The outward-wound triangles of the hull of `points`, or `None` when the
/// points are fewer than 4, too many, or all on one plane (no volume).
pub fn convex_hull(points: &[DVec3]) -> Option<Vec<Face>> {
    let n = points.len();
    if !(4..=MAX_HULL_POINTS).contains(&n) {
        return None;
    }
    let scale = points
        .iter()
        .map(|p| (*p - points[0]).length())
        .fold(0.0, f64::max);
    let epsilon = 1.0e-9 * scale.max(1.0e-9);
    let centre = points
        .iter()
        .fold(DVec3::ZERO, |acc, p| acc + (*p - points[0]))
        / n as f64
        + points[0];
    let mut faces = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let normal = (points[j] - points[i]).cross(points[k] - points[i]);
                let length = normal.length();
                if length <= epsilon * scale {
                    continue;
                }
                let normal = normal / length;
                let side = |p: DVec3| (p - points[i]).dot(normal);
                let (mut above, mut below) = (false, false);
                for (m, &p) in points.iter().enumerate() {
                    if m == i || m == j || m == k {
                        continue;
                    }
                    let s = side(p);
                    above |= s > epsilon;
                    below |= s < -epsilon;
                }
                if above && below {
                    continue;
                }
                if !above && !below {
                    // Every point lies on this triple's plane: the set is flat
                    // and has no hull with volume (faces facing both ways
                    // would make a body with no inside).
                    return None;
                }
                // A supporting plane: a face (coplanar points give overlapping
                // triangles of one plane, harmless for containment tests).
                let outward = side(centre) < 0.0;
                let face = if outward {
                    Face::triangle(i as u32, j as u32, k as u32)
                } else {
                    Face::triangle(i as u32, k as u32, j as u32)
                };
                faces.push(face);
            }
        }
    }
    (!faces.is_empty()).then_some(faces)
}
