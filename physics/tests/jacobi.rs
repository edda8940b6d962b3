//! The Jacobi solver conserves what the constraints conserve: every
//! constraint's corrections are equal and opposite (mass-weighted), so a free
//! body's centre of mass moves as if unconstrained, and a passive system gains
//! no energy.

mod common;

use common::{G, TestResult, world_with};
use quiver_physics::{ConstraintOrder, DVec3, ParticleDesc, SolverKind, SolverSettings, World};

fn jacobi(iterations: u32) -> SolverSettings {
    SolverSettings {
        iterations,
        solver: SolverKind::Jacobi,
        order: ConstraintOrder::Batched,
        ..SolverSettings::default()
    }
}

/// The mass-weighted mean position of every movable particle.
fn centre_of_mass(world: &World) -> DVec3 {
    let (mut sum, mut mass) = (DVec3::ZERO, 0.0);
    for (p, &w) in world
        .particles()
        .positions()
        .iter()
        .zip(world.particles().inverse_masses())
    {
        if w > 0.0 {
            sum += *p / w;
            mass += 1.0 / w;
        }
    }
    sum / mass
}

/// A free, bent chain of three particles of 1, 2 and 3 kg on 1 m rods,
/// spinning and flexing without gravity, its total momentum zero. Returns the
/// centre of mass's largest distance from where it started over 5 s.
fn free_chain_drift(settings: SolverSettings) -> Result<f64, Box<dyn std::error::Error>> {
    let mut world = world_with(DVec3::ZERO, 0.0, settings, 1.0 / 60.0);
    let positions = [DVec3::ZERO, DVec3::X, DVec3::new(1.6, 0.8, 0.0)];
    let velocities = [
        DVec3::new(0.0, -3.0, 1.0),
        DVec3::new(2.0, 1.5, 0.0),
        DVec3::new(-4.0 / 3.0, 0.0, -1.0 / 3.0),
    ];
    let mut ids = Vec::new();
    for ((p, v), m) in positions.iter().zip(velocities).zip([1.0, 2.0, 3.0]) {
        ids.push(world.add_particle(ParticleDesc::new(*p, m).with_velocity(v))?);
    }
    world.add_distance(ids[0], ids[1], None)?;
    world.add_distance(ids[1], ids[2], None)?;
    let start = centre_of_mass(&world);
    let mut drift = 0.0f64;
    for _ in 0..300 {
        world.step();
        drift = drift.max((centre_of_mass(&world) - start).length());
    }
    Ok(drift)
}

#[test]
fn a_free_chain_keeps_its_centre_of_mass() -> TestResult {
    for iterations in [1, 10, 50] {
        let drift = free_chain_drift(jacobi(iterations))?;
        let seidel = free_chain_drift(SolverSettings {
            iterations,
            ..SolverSettings::default()
        })?;
        println!(
            "{iterations} iterations: centre of mass moved {drift:.1e} m (Gauss-Seidel {seidel:.1e} m)"
        );
        assert!(
            drift <= 1.0e-9,
            "Jacobi, {iterations} iterations: {drift} m"
        );
        assert!(seidel <= 1.0e-9, "Gauss-Seidel: {seidel} m");
    }
    Ok(())
}

/// A double pendulum of two 1 kg bobs on 1 m rods, released horizontal,
/// stepped for 3 s. Energy is measured with the central-difference velocity
/// `(p_{n+1} - p_{n-1}) / 2h`, accurate to `O(h²)` at every step. Returns the
/// largest energy above the start and the energy at the end minus the start (J).
fn double_pendulum(settings: SolverSettings) -> Result<(f64, f64), Box<dyn std::error::Error>> {
    let dt = 1.0 / 60.0;
    let mut world = world_with(DVec3::new(0.0, -G, 0.0), 0.0, settings, dt);
    let pivot = world.add_particle(ParticleDesc::new(DVec3::ZERO, 0.0))?;
    let first = world.add_particle(ParticleDesc::new(DVec3::X, 1.0))?;
    let second = world.add_particle(ParticleDesc::new(DVec3::X * 2.0, 1.0))?;
    world.add_distance(pivot, first, None)?;
    world.add_distance(first, second, None)?;
    let h = world.substep_dt();
    let bobs = |w: &World| -> Result<[DVec3; 2], quiver_physics::PhysicsError> {
        Ok([w.position(first)?, w.position(second)?])
    };
    // At rest at the start: its energy is its potential alone.
    let start = 0.0;
    let mut trail = vec![bobs(&world)?];
    let (mut gain, mut last) = (f64::NEG_INFINITY, 0.0);
    for _ in 0..180 {
        world.step();
        trail.push(bobs(&world)?);
        if let [.., before, now, after] = trail[..] {
            let energy: f64 = (0..2)
                .map(|k| {
                    let v = (after[k] - before[k]) / (2.0 * h);
                    0.5 * v.length_squared() + G * now[k].y
                })
                .sum();
            gain = gain.max(energy - start);
            last = energy - start;
        }
    }
    Ok((gain, last))
}

#[test]
fn a_double_pendulum_gains_no_energy() -> TestResult {
    for iterations in [1, 10, 50] {
        let (gain, end) = double_pendulum(jacobi(iterations))?;
        let (seidel_gain, seidel_end) = double_pendulum(SolverSettings {
            iterations,
            ..SolverSettings::default()
        })?;
        println!(
            "{iterations} iterations: Jacobi at most {gain:+.3} J, {end:+.3} J after 3 s \
             (Gauss-Seidel {seidel_gain:+.3} J, {seidel_end:+.3} J)"
        );
        // m g L = 9.81 J. The estimate's own error is O(h²) of the motion.
        assert!(gain < 0.01 * G, "{iterations} iterations: gained {gain} J");
        assert!(
            seidel_gain < 0.01 * G,
            "Gauss-Seidel gained {seidel_gain} J"
        );
    }
    Ok(())
}
