//! Quantisation of positions, velocities and orientations for snapshots. Both
//! sides quantise the same way, so a client can start prediction from exactly
//! the numbers the server sent.

use glam::{DQuat, DVec3};

/// Position resolution: 1/1024 m (under 1 mm).
pub const POSITION_STEP: f64 = 1.0 / 1024.0;
/// Velocity resolution: 1/256 m/s.
pub const VELOCITY_STEP: f64 = 1.0 / 256.0;
/// Largest magnitude a quantised coordinate can hold (m): about ±2,000 km.
pub const POSITION_LIMIT: f64 = (i32::MAX as f64) * POSITION_STEP;

fn clamp_round(v: f64, step: f64) -> i32 {
    let q = (v / step).round();
    if q.is_nan() {
        0
    } else {
        q.clamp(i32::MIN as f64, i32::MAX as f64) as i32
    }
}

pub fn position(p: DVec3) -> [i32; 3] {
    [
        clamp_round(p.x, POSITION_STEP),
        clamp_round(p.y, POSITION_STEP),
        clamp_round(p.z, POSITION_STEP),
    ]
}

pub fn position_from(q: [i32; 3]) -> DVec3 {
    DVec3::new(q[0] as f64, q[1] as f64, q[2] as f64) * POSITION_STEP
}

pub fn velocity(v: DVec3) -> [i32; 3] {
    [
        clamp_round(v.x, VELOCITY_STEP),
        clamp_round(v.y, VELOCITY_STEP),
        clamp_round(v.z, VELOCITY_STEP),
    ]
}

pub fn velocity_from(q: [i32; 3]) -> DVec3 {
    DVec3::new(q[0] as f64, q[1] as f64, q[2] as f64) * VELOCITY_STEP
}

/// A unit quaternion as four i16 components (scaled by 32767), sign-normalised
/// so that `w >= 0`.
pub fn orientation(q: DQuat) -> [i16; 4] {
    let q = q.normalize();
    let q = if q.w < 0.0 { -q } else { q };
    let c = |v: f64| (v * 32767.0).round().clamp(-32767.0, 32767.0) as i16;
    [c(q.x), c(q.y), c(q.z), c(q.w)]
}

pub fn orientation_from(q: [i16; 4]) -> DQuat {
    let v = DQuat::from_xyzw(
        f64::from(q[0]) / 32767.0,
        f64::from(q[1]) / 32767.0,
        f64::from(q[2]) / 32767.0,
        f64::from(q[3]) / 32767.0,
    );
    if v.length_squared() > 0.0 {
        v.normalize()
    } else {
        DQuat::IDENTITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_round_trip_within_half_a_step() {
        for p in [
            DVec3::new(1.2345, -7.0, 1e5),
            DVec3::ZERO,
            DVec3::splat(-0.0004),
        ] {
            let back = position_from(position(p));
            assert!(
                (back - p).abs().max_element() <= POSITION_STEP / 2.0 + 1e-12,
                "{p} -> {back}"
            );
            assert_eq!(
                position(back),
                position(p),
                "quantising twice changes nothing"
            );
        }
    }

    #[test]
    fn orientations_round_trip_closely() {
        let q = DQuat::from_euler(glam::EulerRot::XYZ, 0.3, -2.0, 1.1);
        let back = orientation_from(orientation(q));
        assert!(back.dot(q).abs() > 1.0 - 1e-8);
        assert_eq!(orientation(back), orientation(q));
    }

    #[test]
    fn nan_and_huge_values_clamp_instead_of_panicking() {
        assert_eq!(
            position(DVec3::new(f64::NAN, 1e30, -1e30)),
            [0, i32::MAX, i32::MIN]
        );
    }
}
