//! Helpers shared by the engine's integration tests: world set-up, a seeded
//! random source, and an independent numeric minimiser to check projections.
//!
//! Every test file compiles this module on its own and uses only part of it.
#![allow(dead_code)]

use quiver_physics::{DVec3, ParticleDesc, ParticleId, SolverSettings, World, WorldSettings};

pub type TestResult = Result<(), Box<dyn std::error::Error>>;

pub const G: f64 = 9.81;

/// A world with the given gravity, damping and solver.
pub fn world_with(gravity: DVec3, damping: f64, solver: SolverSettings, dt: f64) -> World {
    let settings = WorldSettings {
        gravity,
        damping,
        solver,
        ..WorldSettings::default()
    };
    World::new(settings, dt).expect("valid test settings")
}

/// A world without gravity or damping, default solver.
pub fn still_world(dt: f64) -> World {
    world_with(DVec3::ZERO, 0.0, SolverSettings::default(), dt)
}

/// A world with standard gravity, no damping, default solver.
pub fn earth_world(dt: f64) -> World {
    world_with(DVec3::new(0.0, -G, 0.0), 0.0, SolverSettings::default(), dt)
}

/// Solver settings with `iterations` and defaults otherwise.
pub fn iterations(iterations: u32) -> SolverSettings {
    SolverSettings {
        iterations,
        ..SolverSettings::default()
    }
}

/// Adds resting particles at `positions` with `masses`.
pub fn add_all(world: &mut World, positions: &[DVec3], masses: &[f64]) -> Vec<ParticleId> {
    positions
        .iter()
        .zip(masses)
        .map(|(&p, &m)| {
            world
                .add_particle(ParticleDesc::new(p, m))
                .expect("valid particle")
        })
        .collect()
}

pub fn positions(world: &World) -> Vec<DVec3> {
    world.particles().positions().to_vec()
}

/// Panics unless every position and velocity is finite.
pub fn assert_finite(world: &World) {
    for (i, p) in world.particles().positions().iter().enumerate() {
        assert!(p.is_finite(), "particle {i} position {p:?}");
    }
    for (i, v) in world.velocities().iter().enumerate() {
        assert!(v.is_finite(), "particle {i} velocity {v:?}");
    }
}

/// Largest distance of any particle from `center`.
pub fn reach(world: &World, center: DVec3) -> f64 {
    world
        .particles()
        .positions()
        .iter()
        .map(|p| (*p - center).length())
        .fold(0.0, f64::max)
}

/// `Σ m_i |after_i - before_i|²`.
pub fn weighted_cost(before: &[DVec3], after: &[DVec3], masses: &[f64]) -> f64 {
    before
        .iter()
        .zip(after)
        .zip(masses)
        .map(|((b, a), m)| m * (*a - *b).length_squared())
        .sum()
}

/// The bit patterns of every coordinate, for bit-identity checks.
pub fn bits(points: &[DVec3]) -> Vec<[u64; 3]> {
    points
        .iter()
        .map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
        .collect()
}

/// The seeded generator the bots and links use too.
#[allow(unused_imports)]
pub use quiver_physics::rng::SplitMix64 as Rng;

/// A scalar constraint function of all positions.
pub type Scalar<'a> = &'a dyn Fn(&[DVec3]) -> f64;

/// Central-difference gradient of `c` at `x`, per particle.
pub fn numeric_gradient(c: Scalar, x: &[DVec3]) -> Vec<DVec3> {
    const H: f64 = 1.0e-6;
    let mut probe = x.to_vec();
    let mut grad = vec![DVec3::ZERO; x.len()];
    for i in 0..x.len() {
        for axis in 0..3 {
            let orig = probe[i][axis];
            probe[i][axis] = orig + H;
            let plus = c(&probe);
            probe[i][axis] = orig - H;
            let minus = c(&probe);
            probe[i][axis] = orig;
            grad[i][axis] = (plus - minus) / (2.0 * H);
        }
    }
    grad
}

/// The minimiser of `Σ m_i |x_i - p_i|²` subject to `c(x) = 0`, by an
/// independent Lagrange-Newton iteration with numeric gradients (immovable
/// particles, `m = 0` meaning infinite mass, are held fixed). At the result
/// `m_i (x_i - p_i) = λ ∇_i c(x)`, the KKT condition.
pub fn kkt_minimum(c: Scalar, p: &[DVec3], masses: &[f64]) -> Vec<DVec3> {
    let w: Vec<f64> = masses
        .iter()
        .map(|&m| if m == 0.0 { 0.0 } else { 1.0 / m })
        .collect();
    let mut x = p.to_vec();
    for _ in 0..100 {
        let grad = numeric_gradient(c, &x);
        // Linearise at x: c(x) + ∇c·(x' - x) = 0 with x' - p = λ W ∇c.
        let d_dot: f64 = grad
            .iter()
            .zip(x.iter().zip(p))
            .map(|(g, (xi, pi))| g.dot(*xi - *pi))
            .sum();
        let denominator: f64 = grad
            .iter()
            .zip(&w)
            .map(|(g, wi)| wi * g.length_squared())
            .sum();
        let lambda = (d_dot - c(&x)) / denominator;
        let next: Vec<DVec3> = p
            .iter()
            .zip(&grad)
            .zip(&w)
            .map(|((pi, g), wi)| *pi + *g * (lambda * wi))
            .collect();
        let change = next
            .iter()
            .zip(&x)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0, f64::max);
        x = next;
        if change < 1.0e-14 {
            break;
        }
    }
    x
}

/// Projects `x` onto `c = 0` by unweighted Newton steps (a feasible point
/// near `x`, for random-perturbation checks).
pub fn project_unweighted(c: Scalar, x: &[DVec3], movable: &[bool]) -> Vec<DVec3> {
    let mut x = x.to_vec();
    for _ in 0..50 {
        let value = c(&x);
        if value.abs() < 1.0e-13 {
            break;
        }
        let grad = numeric_gradient(c, &x);
        let norm: f64 = grad
            .iter()
            .zip(movable)
            .filter(|(_, m)| **m)
            .map(|(g, _)| g.length_squared())
            .sum();
        for ((xi, g), m) in x.iter_mut().zip(&grad).zip(movable) {
            if *m {
                *xi -= *g * (value / norm);
            }
        }
    }
    x
}

/// Largest `|a_i - b_i|`.
pub fn max_diff(a: &[DVec3], b: &[DVec3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (*x - *y).length())
        .fold(0.0, f64::max)
}

/// The angle at `b` between `b→a` and `b→c`.
pub fn angle_at(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let (u, v) = (a - b, c - b);
    (u.dot(v) / (u.length() * v.length()))
        .clamp(-1.0, 1.0)
        .acos()
}

/// Signed volume of the tetrahedron `(a, b, c, d)`.
pub fn tetra_volume(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> f64 {
    (b - a).dot((c - a).cross(d - a)) / 6.0
}
