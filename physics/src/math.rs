//! Small numerical tools the constraints need: a symmetric 3×3 eigensolver and a
//! safe normalisation. Deterministic: the same input gives the same bits.

use glam::{DMat3, DVec3};

/// Lengths below this are treated as zero when a direction is needed (metres).
pub const DIRECTION_EPSILON: f64 = 1.0e-12;

/// `v / |v|`, or `fallback` when `v` is too short to have a direction.
pub fn normalize_or(v: DVec3, fallback: DVec3) -> DVec3 {
    let length = v.length();
    if length > DIRECTION_EPSILON && length.is_finite() {
        v / length
    } else {
        fallback
    }
}

/// Eigen-decomposition of a symmetric 3×3 matrix by cyclic Jacobi rotations.
/// Returns the eigenvalues in ascending order and the matching unit eigenvectors
/// as the columns of the matrix. Always finite for finite input.
pub fn symmetric_eigen(m: DMat3) -> ([f64; 3], [DVec3; 3]) {
    let mut a = m.to_cols_array_2d();
    let mut v = DMat3::IDENTITY.to_cols_array_2d();
    for _sweep in 0..32 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        let scale = a[0][0].abs() + a[1][1].abs() + a[2][2].abs();
        if off <= f64::EPSILON * scale * 1e-3 || off == 0.0 {
            break;
        }
        for (p, q) in [(0usize, 1usize), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            // The rotation that zeroes a[p][q] (Golub & Van Loan, sym. Schur 2x2).
            let tau = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = tau.signum() / (tau.abs() + (1.0 + tau * tau).sqrt());
            let t = if tau == 0.0 { 1.0 } else { t };
            let c = 1.0 / (1.0 + t * t).sqrt();
            let s = t * c;
            for k in 0..3 {
                let akp = a[k][p];
                let akq = a[k][q];
                a[k][p] = c * akp - s * akq;
                a[k][q] = s * akp + c * akq;
            }
            for k in 0..3 {
                let apk = a[p][k];
                let aqk = a[q][k];
                a[p][k] = c * apk - s * aqk;
                a[q][k] = s * apk + c * aqk;
            }
            for row in &mut v {
                let vp = row[p];
                let vq = row[q];
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    // `v` is stored as columns-of-arrays: v[col][row]; transpose the rotation use above.
    let vectors = DMat3::from_cols_array_2d(&v).transpose();
    let mut pairs = [
        (a[0][0], vectors.x_axis),
        (a[1][1], vectors.y_axis),
        (a[2][2], vectors.z_axis),
    ];
    pairs.sort_by(|l, r| l.0.total_cmp(&r.0));
    (
        [pairs[0].0, pairs[1].0, pairs[2].0],
        [
            normalize_or(pairs[0].1, DVec3::X),
            normalize_or(pairs[1].1, DVec3::Y),
            normalize_or(pairs[2].1, DVec3::Z),
        ],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigen_recovers_a_known_decomposition() {
        let axis = DVec3::new(1.0, 2.0, 3.0).normalize();
        let rotation = DMat3::from_axis_angle(axis, 0.7);
        let diagonal = DMat3::from_diagonal(DVec3::new(5.0, 0.5, 2.0));
        let m = rotation * diagonal * rotation.transpose();
        let (values, vectors) = symmetric_eigen(m);
        assert!((values[0] - 0.5).abs() < 1e-12, "{values:?}");
        assert!((values[1] - 2.0).abs() < 1e-12, "{values:?}");
        assert!((values[2] - 5.0).abs() < 1e-12, "{values:?}");
        for (value, vector) in values.iter().zip(vectors) {
            let residual = m * vector - vector * *value;
            assert!(residual.length() < 1e-10, "{residual:?}");
            assert!((vector.length() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn eigen_of_zero_and_identity_is_finite() {
        for m in [DMat3::ZERO, DMat3::IDENTITY] {
            let (values, vectors) = symmetric_eigen(m);
            assert!(values.iter().all(|v| v.is_finite()));
            assert!(
                vectors
                    .iter()
                    .all(|v| v.is_finite() && (v.length() - 1.0).abs() < 1e-12)
            );
        }
    }

    #[test]
    fn normalize_or_falls_back_on_zero() {
        assert_eq!(normalize_or(DVec3::ZERO, DVec3::Y), DVec3::Y);
        assert_eq!(normalize_or(DVec3::new(0.0, 3.0, 0.0), DVec3::X), DVec3::Y);
    }
}
