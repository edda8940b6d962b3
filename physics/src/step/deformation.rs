//! Stage 4½: deformation damping, after the solve of every substep, for the
//! bodies given a factor `k` ([`crate::World::set_deformation_damping`]): each
//! member's motion over the substep is moved by `k` towards the body's rigid
//! motion over it, as in Müller et al. 2007 (§3.5), which damps velocities
//! towards `v_cm + ω × r_i`. Here the rigid motion is the best-fit rigid
//! transform from the previous positions to the current ones (Kabsch, as the
//! pose stage finds it: `bodies/pose.rs`), and each previous position is
//! moved by `k` towards where that transform puts it: a rigid motion, spin
//! included, is then left exactly as it is (a linear `ω × r` is not Verlet's
//! chord of a turn, and damping towards it slows a spinning body).
//!
//! The fit keeps the momentum (the mean displacement is unchanged) but not
//! quite the angular momentum: what it changes is given back as a small
//! turn of every member (`δω × r`, `δω = I⁻¹ ΔL`), so a damped body falls,
//! is thrown, rolls and collides as before, both kept; only the motion of
//! its members relative to each other is removed. What it stands for: the
//! gas of a balloon has mass and viscosity, the volume constraint none, so a
//! light skin pushed by a massless gas keeps whatever velocity each
//! projection gave it, flaps, and bounces a heavy load off its
//! half-converged, stretched skin (a 20 kg plate on the 0.5 kg `balloon`:
//! the skin's fastest particle moves 2.8× faster than the plate in a step;
//! `scene/tests/balloon.rs`).
//!
//! Velocities are Verlet's `p - p_old`, so the stage rewrites `p_old`;
//! immovable members (`w = 0`) neither count nor move.

use glam::{DMat3, DQuat, DVec3};

use crate::bodies::pose;
use crate::particles::Particles;

/// One damped body: its index, members and the factor, in `(0, 1]`, and the
/// scratch of its fit.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Damped {
    pub(crate) body: u32,
    pub(crate) members: Vec<u32>,
    pub(crate) factor: f64,
    movable: Vec<u32>,
    now: Vec<DVec3>,
    before: Vec<DVec3>,
    masses: Vec<f64>,
}

impl Damped {
    pub(crate) fn new(body: u32, members: Vec<u32>, factor: f64) -> Self {
        Self {
            body,
            members,
            factor,
            movable: Vec::new(),
            now: Vec::new(),
            before: Vec::new(),
            masses: Vec::new(),
        }
    }
}

/// Damps every body of `damped` (see the module's notes).
pub(crate) fn damp(particles: &mut Particles, damped: &mut [Damped]) {
    for body in damped {
        damp_one(particles, body);
    }
}

fn damp_one(particles: &mut Particles, body: &mut Damped) {
    let Particles {
        position,
        previous,
        inv_mass,
        ..
    } = particles;
    body.movable.clear();
    body.movable.extend(
        body.members
            .iter()
            .copied()
            .filter(|&i| inv_mass[i as usize] > 0.0),
    );
    if body.movable.is_empty() {
        return;
    }
    let (movable, now, before, masses) = (
        &body.movable,
        &mut body.now,
        &mut body.before,
        &mut body.masses,
    );
    masses.clear();
    masses.extend(movable.iter().map(|&i| 1.0 / inv_mass[i as usize]));
    let total: f64 = masses.iter().sum();
    // Offsets from the first member, so the fit stays precise far from the
    // origin; the centres are mass-weighted.
    let origin = position[movable[0] as usize];
    let centre_of = |points: &mut dyn Iterator<Item = DVec3>| {
        points
            .zip(masses.iter())
            .fold(DVec3::ZERO, |acc, (p, m)| acc + (p - origin) * *m)
            / total
    };
    let centre_before = centre_of(&mut movable.iter().map(|&i| previous[i as usize]));
    now.clear();
    now.extend(movable.iter().map(|&i| position[i as usize] - origin));
    before.clear();
    before.extend(
        movable
            .iter()
            .map(|&i| previous[i as usize] - origin - centre_before),
    );
    // The turn from the previous shape to the current one.
    let fit = pose::recover(now, masses, before, DQuat::IDENTITY);
    let back = fit.orientation.inverse();
    // Moving the previous positions changes the angular momentum about the
    // centre, `Σ m r × (p - p_old)`, by `Σ m r × (p_old - p_old')`:
    // added up here, given back below as a turn `δω` of all of them.
    let (mut turned, mut inertia) = (DVec3::ZERO, DMat3::ZERO);
    for ((&i, &x), &m) in movable.iter().zip(now.iter()).zip(masses.iter()) {
        let r = x - fit.position;
        let rigid = origin + centre_before + back * r;
        let old = &mut previous[i as usize];
        let shift = body.factor * (rigid - *old);
        *old += shift;
        turned += m * r.cross(shift);
        let rx = cross_matrix(r);
        inertia += m * (rx * rx.transpose());
    }
    // Members on one line (or in one point) have no inertia about it: no
    // turn is given back then.
    let scale = inertia.x_axis.length() + inertia.y_axis.length() + inertia.z_axis.length();
    if inertia.determinant().abs() <= 1.0e-12 * scale.powi(3) {
        return;
    }
    // `Σ m r × (δω × r) = I δω`: moving each `p_old` by `-δω × r` gives
    // `I δω` back to the angular momentum, and nothing to the momentum.
    let spin = inertia.inverse() * turned;
    for (&i, &x) in movable.iter().zip(now.iter()) {
        previous[i as usize] -= spin.cross(x - fit.position);
    }
}

/// `[r]×`, the cross-product matrix: `[r]× v = r × v`.
fn cross_matrix(r: DVec3) -> DMat3 {
    DMat3::from_cols(
        DVec3::new(0.0, r.z, -r.y),
        DVec3::new(-r.z, 0.0, r.x),
        DVec3::new(r.y, -r.x, 0.0),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::ParticleDesc;

    /// Particles at `x` that moved by `d` over the last substep.
    fn particles(points: &[(DVec3, DVec3, f64)]) -> Particles {
        let mut p = Particles::default();
        for &(x, d, m) in points {
            let id = p.push(&ParticleDesc::new(x, m), 1.0, DVec3::ZERO);
            p.previous[id.index()] = x - d;
        }
        p
    }

    fn moves(p: &Particles) -> Vec<DVec3> {
        p.position
            .iter()
            .zip(&p.previous)
            .map(|(x, o)| *x - *o)
            .collect()
    }

    fn damp_all(p: &mut Particles, factor: f64) {
        let all = (0..p.len() as u32).collect();
        damp(p, &mut [Damped::new(0, all, factor)]);
    }

    #[test]
    fn a_rigid_motion_is_kept_whole() {
        let turn = DQuat::from_axis_angle(DVec3::new(0.3, -1.0, 2.0).normalize(), 0.4);
        let shift = DVec3::new(1.0, 2.0, -0.5);
        let centre = DVec3::new(1e4, 0.25, 0.5);
        let offsets = [
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.0, 2.0, 0.0),
            DVec3::new(0.0, 0.0, 1.5),
            DVec3::new(-1.0, -1.0, 0.5),
        ];
        let mut p = particles(&offsets.map(|r| {
            let now = centre + shift + turn * r;
            (now, now - (centre + r), 2.0)
        }));
        let before = moves(&p);
        damp_all(&mut p, 1.0);
        for (a, b) in before.iter().zip(moves(&p)) {
            assert!((*a - b).length() < 1e-9, "{a} became {b}");
        }
    }

    #[test]
    fn relative_motion_goes_and_both_momenta_stay() {
        let masses = [1.0, 3.0, 2.0, 0.5];
        let mut p = particles(&[
            (DVec3::new(0.0, 0.0, 0.0), DVec3::new(0.0, 0.01, 0.0), 1.0),
            (DVec3::new(1.0, 0.0, 0.0), DVec3::new(0.0, -0.03, 0.0), 3.0),
            (DVec3::new(0.0, 1.0, 0.0), DVec3::new(0.02, 0.0, 0.0), 2.0),
            (DVec3::new(0.0, 0.0, 1.0), DVec3::new(0.0, 0.0, 0.05), 0.5),
        ]);
        let momenta = |p: &Particles| -> (DVec3, DVec3) {
            let d = moves(p);
            let linear: DVec3 = d.iter().zip(masses).map(|(d, m)| m * *d).sum();
            let angular: DVec3 = (0..4).map(|i| masses[i] * p.position[i].cross(d[i])).sum();
            (linear, angular)
        };
        // How much the members' distances changed over the substep.
        let stretch = |p: &Particles| -> f64 {
            let d = |x: &[DVec3], i: usize, j: usize| (x[i] - x[j]).length();
            [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
                .iter()
                .map(|&(i, j)| (d(&p.position, i, j) - d(&p.previous, i, j)).abs())
                .fold(0.0, f64::max)
        };
        let (linear, angular) = momenta(&p);
        let start = stretch(&p);
        for factor in [0.5, 1.0] {
            damp_all(&mut p, factor);
            let (l, a) = momenta(&p);
            assert!((l - linear).length() < 1e-12, "{factor}: momentum {l}");
            assert!(
                (a - angular).length() < 1e-12,
                "{factor}: angular momentum {a}"
            );
        }
        assert!(
            stretch(&p) < 1e-2 * start,
            "distances still change by {} (from {start})",
            stretch(&p)
        );
    }

    #[test]
    fn immovable_members_are_left_alone() {
        let mut p = particles(&[
            (DVec3::ZERO, DVec3::ZERO, 0.0),
            (DVec3::X, DVec3::Y, 1.0),
            (DVec3::Z, -DVec3::Y, 1.0),
        ]);
        damp_all(&mut p, 1.0);
        assert_eq!(p.previous[0], DVec3::ZERO);
        assert_eq!(p.position[0], DVec3::ZERO);
    }
}
