//! Pose recovery: the rigid transform that best maps a body's rest shape onto
//! its particles now.
//!
//! Position: the mass-weighted centre of the particles. Orientation: the
//! rotation `R` maximising `Σ m_i (p_i - c)·R r_i`, the rotational part of the
//! moment matrix `A = Σ m_i (p_i - c) r_iᵀ` (Kabsch; polar decomposition). It is
//! found as in Müller et al., "A Robust Method to Extract the Rotational Part of
//! Deformations" (2016): starting from last step's rotation, repeatedly rotate
//! by `ω = Σ_k r_k × a_k / (|Σ_k r_k · a_k| + ε)` (columns `r_k` of `R`, `a_k` of
//! `A`). Warm-started, a couple of iterations suffice; it never fails, even for
//! degenerate (flat, collinear) shapes.

use glam::{DMat3, DQuat, DVec3};

/// Position and orientation of a rigid body.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Pose {
    pub position: DVec3,
    pub orientation: DQuat,
}

impl Pose {
    /// Where rest offset `r` sits under this pose.
    pub fn transform(&self, r: DVec3) -> DVec3 {
        self.position + self.orientation * r
    }
}

const MAX_ITERATIONS: usize = 200;

/// Recovers the pose of `rest` (offsets from the rest centre) given particle
/// `positions` and `masses` (infinite mass as `f64::INFINITY` is not supported:
/// pass a large finite weight), starting from `guess`.
pub fn recover(positions: &[DVec3], masses: &[f64], rest: &[DVec3], guess: DQuat) -> Pose {
    let total: f64 = masses.iter().sum();
    let origin = positions[0];
    let centre = positions
        .iter()
        .zip(masses)
        .fold(DVec3::ZERO, |acc, (p, m)| acc + (*p - origin) * *m)
        / total
        + origin;
    let mut a = DMat3::ZERO;
    for ((p, m), r) in positions.iter().zip(masses).zip(rest) {
        let d = (*p - centre) * *m;
        a += DMat3::from_cols(d * r.x, d * r.y, d * r.z);
    }
    let mut q = guess.normalize();
    for _ in 0..MAX_ITERATIONS {
        let r = DMat3::from_quat(q);
        let numerator =
            r.x_axis.cross(a.x_axis) + r.y_axis.cross(a.y_axis) + r.z_axis.cross(a.z_axis);
        let denominator =
            (r.x_axis.dot(a.x_axis) + r.y_axis.dot(a.y_axis) + r.z_axis.dot(a.z_axis)).abs()
                + 1.0e-12;
        let omega = numerator / denominator;
        let angle = omega.length();
        if angle < 1.0e-12 {
            break;
        }
        q = (DQuat::from_axis_angle(omega / angle, angle) * q).normalize();
    }
    Pose {
        position: centre,
        orientation: q,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_rotated_translated_box() {
        let rest: Vec<DVec3> = (0..8)
            .map(|i| {
                DVec3::new(
                    if i & 1 == 0 { -0.5 } else { 0.5 },
                    if i & 2 == 0 { -0.25 } else { 0.25 },
                    if i & 4 == 0 { -1.0 } else { 1.0 },
                )
            })
            .collect();
        let truth = DQuat::from_euler(glam::EulerRot::XYZ, 0.3, -1.2, 2.5);
        let offset = DVec3::new(1e5, 3.0, -7.0);
        let positions: Vec<DVec3> = rest.iter().map(|r| offset + truth * *r).collect();
        let masses = vec![1.0; 8];
        let pose = recover(&positions, &masses, &rest, DQuat::IDENTITY);
        assert!((pose.position - offset).length() < 1e-9);
        assert!(
            pose.orientation.dot(truth).abs() > 1.0 - 1e-10,
            "{:?}",
            pose.orientation
        );
    }
}
