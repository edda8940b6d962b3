//! What is measured on a world between steps (never inside a timed step):
//! relative stretch of distance constraints, penetration of contacts, speed,
//! bounds, finiteness, energy; and the distances between two runs' positions.

use quiver_physics::constraints::{ConstraintSet, PairConstraint};
use quiver_physics::{DVec3, Energy, World};

/// The mechanical energy at the middle of the last substep (J): kinetic from
/// the Verlet velocity `(p - p_old) / h` (the mean over that substep), gravity
/// at the midpoint `(p + p_old) / 2`, springs at the end positions. Under
/// constant acceleration both halves are then read at one instant, so a free
/// fall's energy is constant to rounding at any step, where pairing the mean
/// velocity with the end position is off by `m v·g h / 2`.
pub fn midpoint_energy(world: &World) -> Energy {
    let inv_h = 1.0 / world.substep_dt();
    let g = world.settings().gravity;
    let particles = world.particles();
    let mut energy = Energy::default();
    for ((p, o), &w) in particles
        .positions()
        .iter()
        .zip(particles.previous_positions())
        .zip(particles.inverse_masses())
    {
        if w > 0.0 {
            let m = 1.0 / w;
            energy.kinetic += 0.5 * m * ((*p - *o) * inv_h).length_squared();
            energy.gravitational -= m * g.dot(0.5 * (*p + *o));
        }
    }
    energy.elastic = world.energy().elastic;
    energy
}

/// The largest relative stretch `(|a-b| - L) / L` of the scene's rods (either
/// way) and ropes (stretch only); `None` when the scene has neither.
pub fn max_relative_stretch(world: &World) -> Option<f64> {
    let pos = world.particles().positions();
    let relative = |c: &PairConstraint| {
        ((pos[c.a as usize] - pos[c.b as usize]).length() - c.length) / c.length
    };
    let store = world.constraints();
    let rods = store.distance.as_ref().map(|set| {
        set.constraints()
            .iter()
            .map(|c| relative(c).abs())
            .fold(0.0, f64::max)
    });
    let ropes = store.max_distance.as_ref().map(|set| {
        set.constraints()
            .iter()
            .map(|c| relative(c).max(0.0))
            .fold(0.0, f64::max)
    });
    match (rods, ropes) {
        (None, None) => None,
        (a, b) => Some(a.unwrap_or(0.0).max(b.unwrap_or(0.0))),
    }
}

/// The deepest penetration left (m): the violation, now, of the contacts the
/// last substep made (sphere–sphere, sphere–static, points in hulls), of the
/// half-space constraints and of the minimum distances; `None` when the scene
/// has none of these.
pub fn max_penetration(world: &World) -> Option<f64> {
    let store = world.constraints();
    let particles = world.particles();
    let sets: [Option<&dyn ConstraintSet>; 5] = [
        store.contact.as_ref().map(|s| s as &dyn ConstraintSet),
        store
            .static_contact
            .as_ref()
            .map(|s| s as &dyn ConstraintSet),
        store.body_contact.as_ref().map(|s| s as &dyn ConstraintSet),
        store.plane.as_ref().map(|s| s as &dyn ConstraintSet),
        store.min_distance.as_ref().map(|s| s as &dyn ConstraintSet),
    ];
    let mut any = false;
    let mut deepest = 0.0f64;
    for set in sets.into_iter().flatten() {
        any = true;
        deepest = deepest.max(set.max_violation(particles));
    }
    any.then_some(deepest)
}

/// Whether the world may have collision contacts: then [`max_penetration`]
/// becomes meaningful only after the first step made them.
pub fn collides(world: &World) -> bool {
    let c = world.constraints();
    c.contact.is_some()
        || c.static_contact.is_some()
        || c.body_contact.is_some()
        || c.plane.is_some()
        || c.min_distance.is_some()
        || world
            .particles()
            .radii()
            .iter()
            .filter(|r| **r > 0.0)
            .count()
            >= 2
}

/// The root mean square Verlet speed of the movable particles (m/s), and
/// whether every position and velocity is finite.
pub fn rms_speed(world: &World) -> (f64, bool) {
    let inv_h = 1.0 / world.substep_dt();
    let particles = world.particles();
    let mut sum = 0.0;
    let mut count = 0usize;
    let mut finite = true;
    for ((p, o), w) in particles
        .positions()
        .iter()
        .zip(particles.previous_positions())
        .zip(particles.inverse_masses())
    {
        finite &= p.is_finite() && o.is_finite();
        if *w > 0.0 {
            sum += ((*p - *o) * inv_h).length_squared();
            count += 1;
        }
    }
    let rms = if count == 0 {
        0.0
    } else {
        (sum / count as f64).sqrt()
    };
    (rms, finite && rms.is_finite())
}

/// An axis-aligned box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    pub min: DVec3,
    pub max: DVec3,
}

impl Bounds {
    pub fn of(points: &[DVec3]) -> Bounds {
        let mut b = Bounds {
            min: DVec3::INFINITY,
            max: DVec3::NEG_INFINITY,
        };
        b.include(points);
        b
    }

    pub fn include(&mut self, points: &[DVec3]) {
        for p in points {
            self.min = self.min.min(*p);
            self.max = self.max.max(*p);
        }
    }

    /// Grown by `margin` on every side.
    pub fn grown(&self, margin: f64) -> Bounds {
        Bounds {
            min: self.min - DVec3::splat(margin),
            max: self.max + DVec3::splat(margin),
        }
    }

    pub fn diagonal(&self) -> f64 {
        (self.max - self.min).length()
    }

    pub fn contains_all(&self, points: &[DVec3]) -> bool {
        points
            .iter()
            .all(|p| p.cmpge(self.min).all() && p.cmple(self.max).all())
    }
}

/// RMS and largest distance between two position lists of one scene (m).
pub fn position_error(a: &[DVec3], b: &[DVec3]) -> (f64, f64) {
    if a.is_empty() || a.len() != b.len() {
        return (f64::NAN, f64::NAN);
    }
    let mut sum = 0.0;
    let mut largest = 0.0f64;
    for (p, q) in a.iter().zip(b) {
        let d = (*p - *q).length();
        sum += d * d;
        largest = if d > largest || d.is_nan() {
            d
        } else {
            largest
        };
    }
    ((sum / a.len() as f64).sqrt(), largest)
}

/// The time average of the RMS distance between two sampled runs over their
/// first `count` samples after the start (the start itself, equal in both, is
/// left out); NaN when either run has fewer.
pub fn mean_error(a: &[Vec<DVec3>], b: &[Vec<DVec3>], count: usize) -> f64 {
    if count == 0 || a.len() <= count || b.len() <= count {
        return f64::NAN;
    }
    let sum: f64 = (1..=count).map(|j| position_error(&a[j], &b[j]).0).sum();
    sum / count as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn position_error_of_a_shift() {
        let a = [DVec3::ZERO, DVec3::X];
        let b = [DVec3::new(0.0, 3.0, 4.0), DVec3::X];
        let (rms, max) = position_error(&a, &b);
        assert!((rms - (25.0f64 / 2.0).sqrt()).abs() < 1e-12);
        assert_eq!(max, 5.0);
        assert_eq!(position_error(&a, &a), (0.0, 0.0));
        assert!(position_error(&a, &b[..1]).0.is_nan());
    }

    #[test]
    fn mean_error_averages_after_the_start() {
        let at = |x: f64| vec![DVec3::new(x, 0.0, 0.0)];
        let a = vec![at(0.0), at(1.0), at(2.0), at(3.0)];
        let b = vec![at(0.0), at(0.0), at(0.0), at(0.0)];
        assert_eq!(mean_error(&a, &b, 2), 1.5);
        assert_eq!(mean_error(&a, &b, 3), 2.0);
        assert!(mean_error(&a, &b, 4).is_nan());
        assert!(mean_error(&a, &b, 0).is_nan());
    }

    #[test]
    fn midpoint_energy_of_a_free_fall_is_constant() {
        let mut world =
            World::new(quiver_physics::WorldSettings::default(), 1.0 / 30.0).expect("world");
        world
            .add_particle(quiver_physics::ParticleDesc::new(
                DVec3::new(0.0, 100.0, 0.0),
                2.0,
            ))
            .expect("particle");
        world.step();
        let start = midpoint_energy(&world).total();
        for _ in 0..60 {
            world.step();
        }
        assert!((midpoint_energy(&world).total() - start).abs() < 1e-9);
    }

    #[test]
    fn bounds_grow_and_contain() {
        let b = Bounds::of(&[DVec3::ZERO, DVec3::ONE]);
        assert!(b.contains_all(&[DVec3::splat(0.5)]));
        assert!(!b.contains_all(&[DVec3::splat(1.5)]));
        assert!(b.grown(1.0).contains_all(&[DVec3::splat(1.5)]));
        assert!((b.diagonal() - 3.0f64.sqrt()).abs() < 1e-12);
    }
}
