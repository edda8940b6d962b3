//! The engine against closed-form physics: free fall, a pendulum's period, a
//! hanging chain's catenary, and damping that does not depend on the step.

mod common;

use std::f64::consts::PI;

use common::{G, TestResult, earth_world, iterations, still_world, world_with};
use quiver_physics::{DVec3, ParticleDesc, ParticleId, World};

#[test]
fn free_fall_is_exact_for_constant_gravity() -> TestResult {
    let g = DVec3::new(0.0, -G, 0.0);
    for dt in [1.0 / 240.0, 1.0 / 60.0, 1.0 / 7.0, 0.5] {
        let mut world = earth_world(dt);
        let p0 = DVec3::new(1.0, 20.0, -3.0);
        let v0 = DVec3::new(2.0, 15.0, -1.5);
        let id = world.add_particle(ParticleDesc::new(p0, 2.0).with_velocity(v0))?;
        for _ in 0..(4.0 / dt).round() as usize {
            world.step();
            let t = world.time();
            let exact = p0 + v0 * t + g * (0.5 * t * t);
            let error = (world.position(id)? - exact).length();
            assert!(error < 1.0e-9, "dt {dt}, t {t}: error {error}");
        }
    }
    Ok(())
}

/// A pendulum of length `length` released at `angle` from a pivot of infinite mass.
fn pendulum(
    dt: f64,
    length: f64,
    angle: f64,
) -> Result<(World, ParticleId), Box<dyn std::error::Error>> {
    let mut world = earth_world(dt);
    let pivot = world.add_particle(ParticleDesc::new(DVec3::ZERO, 0.0))?;
    let bob = world.add_particle(ParticleDesc::new(
        DVec3::new(length * angle.sin(), -length * angle.cos(), 0.0),
        1.0,
    ))?;
    world.add_distance(pivot, bob, Some(length))?;
    Ok((world, bob))
}

/// Times at which `x` crosses zero, linearly interpolated between steps.
fn zero_crossings(
    world: &mut World,
    id: ParticleId,
    steps: usize,
) -> Result<Vec<f64>, Box<dyn std::error::Error>> {
    let mut crossings = Vec::new();
    let (mut t0, mut x0) = (world.time(), world.position(id)?.x);
    for _ in 0..steps {
        world.step();
        let (t1, x1) = (world.time(), world.position(id)?.x);
        if x0 != 0.0 && x0.signum() != x1.signum() {
            crossings.push(t0 + (t1 - t0) * x0 / (x0 - x1));
        }
        (t0, x0) = (t1, x1);
    }
    Ok(crossings)
}

#[test]
fn small_angle_pendulum_period_at_120_hz() -> TestResult {
    let length = 1.0;
    let (mut world, bob) = pendulum(1.0 / 120.0, length, 0.05)?;
    let crossings = zero_crossings(&mut world, bob, 120 * 20)?;
    assert!(crossings.len() >= 15, "{} crossings", crossings.len());
    let first = crossings[0];
    let last = crossings[crossings.len() - 1];
    let period = 2.0 * (last - first) / (crossings.len() - 1) as f64;
    let expected = 2.0 * PI * (length / G).sqrt();
    let error = (period - expected).abs() / expected;
    // Measured: about 0.03% (the finite-amplitude correction alone is 0.016%).
    assert!(
        error < 0.01,
        "period {period} vs {expected}: {:.4}%",
        error * 100.0
    );
    assert!(
        error < 1.0e-3,
        "period {period} vs {expected}: {:.4}%",
        error * 100.0
    );
    Ok(())
}

/// The catenary parameter `a` with `2 a sinh(span / 2a) = length`, by bisection.
fn catenary_parameter(span: f64, length: f64) -> f64 {
    let f = |a: f64| 2.0 * a * (span / (2.0 * a)).sinh() - length;
    let (mut lo, mut hi) = (span / 50.0, 1.0e3 * span);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        // f decreases with a.
        if f(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn a_chain_pinned_at_both_ends_hangs_as_a_catenary() -> TestResult {
    let (span, length, segments): (f64, f64, usize) = (2.0, 3.0, 40);
    let piece = length / segments as f64;
    // Start as a V of the right length, then let it settle under heavy damping.
    let depth = ((length / 2.0).powi(2) - (span / 2.0).powi(2)).sqrt();
    let mut world = world_with(DVec3::new(0.0, -G, 0.0), 0.9, iterations(120), 1.0 / 60.0);
    let mut ids = Vec::new();
    for i in 0..=segments {
        let s = i as f64 / segments as f64;
        let (x, y) = if s <= 0.5 {
            (span * s, -depth * 2.0 * s)
        } else {
            (span * s, -depth * 2.0 * (1.0 - s))
        };
        let mass = if i == 0 || i == segments { 0.0 } else { 0.1 };
        ids.push(world.add_particle(ParticleDesc::new(DVec3::new(x, y, 0.0), mass))?);
    }
    for pair in ids.windows(2) {
        world.add_distance(pair[0], pair[1], Some(piece))?;
    }
    for _ in 0..60 * 20 {
        world.step();
    }
    let stretch = world.max_violation();
    assert!(stretch < 1.0e-2 * piece, "rods stretched by {stretch}");

    let a = catenary_parameter(span, length);
    let sag = a * (span / (2.0 * a)).cosh() - a;
    let curve = |x: f64| a * ((x - span / 2.0) / a).cosh() - a * (span / (2.0 * a)).cosh();
    let points: Vec<DVec3> = ids
        .iter()
        .map(|&id| world.position(id))
        .collect::<Result<_, _>>()?;
    let lowest = points.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
    let sag_error = (-lowest - sag).abs() / sag;
    // Measured: about 0.4% for sag and shape (a 40-link chain is a discrete
    // catenary, and 120 Gauss-Seidel iterations leave it 0.5% stretched).
    assert!(
        sag_error < 0.02,
        "sag {} vs {sag}: {:.3}%",
        -lowest,
        sag_error * 100.0
    );
    let shape_error = points
        .iter()
        .map(|p| (p.y - curve(p.x)).abs())
        .fold(0.0, f64::max)
        / sag;
    assert!(
        shape_error < 0.02,
        "shape off by {:.3}% of the sag",
        shape_error * 100.0
    );
    assert!(points.iter().all(|p| p.z.abs() < 1.0e-12), "left its plane");
    Ok(())
}

#[test]
fn damping_per_second_does_not_depend_on_the_rate() -> TestResult {
    let v0 = DVec3::new(3.0, -1.0, 2.0);
    for hz in [30.0, 60.0, 240.0] {
        let mut world = still_world(1.0 / hz);
        world.set_damping(0.5)?;
        let id = world.add_particle(ParticleDesc::new(DVec3::ZERO, 1.0).with_velocity(v0))?;
        for _ in 0..hz as usize {
            world.step();
        }
        let v = world.velocity(id)?;
        let error = (v - v0 * 0.5).length() / (v0 * 0.5).length();
        assert!(error < 0.01, "{hz} Hz: velocity {v:?}");
        // The per-step factor (1 - d)^h compounds to exactly 1 - d per second.
        assert!(error < 1.0e-12, "{hz} Hz: relative error {error}");
    }
    Ok(())
}

#[test]
fn linear_drag_decays_velocity_exponentially() -> TestResult {
    // F = -k v on mass m: v(t) = v0 exp(-k t / m), at any rate.
    let (k, m) = (0.8, 2.0);
    let v0 = DVec3::new(0.0, 4.0, 1.0);
    for hz in [20.0, 60.0, 500.0] {
        let mut world = still_world(1.0 / hz);
        let id = world.add_particle(
            ParticleDesc::new(DVec3::ZERO, m)
                .with_velocity(v0)
                .with_drag(k),
        )?;
        for _ in 0..(2.0 * hz) as usize {
            world.step();
        }
        let expected = v0 * (-k * 2.0 / m).exp();
        let error = (world.velocity(id)? - expected).length() / expected.length();
        assert!(error < 1.0e-9, "{hz} Hz: relative error {error}");
    }
    Ok(())
}
