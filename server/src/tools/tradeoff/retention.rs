//! What a setting keeps of rotation and swing, on two scenes of the tool's own
//! making stepped like the setting (its step, substeps, iterations, solver)
//! with the user's scene's damping, so a user sees what their stepping does
//! to any body, whatever their own scene holds:
//!
//! - **spin**: a free 1 kg box (0.6 × 0.4 × 0.2 m, 8 particles and 28 rods)
//!   spun at one turn a second about a tilted axis, gravity off: `|L|` after
//!   [`SPIN_SECONDS`] over `|L|` at the start;
//! - **swing**: a 1 kg bob on a 1 m rod released at rest 60° from the
//!   vertical, under the scene's gravity (9.81 m/s² when it has none): the
//!   largest angle of the last full swing before [`SWING_SECONDS`] over 60°.
//!
//! Projection loses both (docs/TRADEOFF.md, "Rotation lost to projection"):
//! a particle on a circle is predicted along the tangent and pulled back along
//! the radius, so each substep keeps the chord's speed, not the arc's.

use std::f64::consts::{FRAC_PI_3, TAU};

use quiver_physics::{DQuat, DVec3, Material, ParticleDesc, ParticleId, World, WorldSettings};

use super::grid::Setting;

/// How long the box spins (s).
pub const SPIN_SECONDS: f64 = 5.0;
/// How long the pendulum swings (s).
pub const SWING_SECONDS: f64 = 10.0;

/// The box's angular speed (rad/s): one turn a second.
const SPIN: f64 = TAU;

/// Both figures for one setting.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Retention {
    /// `|L|` kept by the free box after [`SPIN_SECONDS`] (1 = all).
    pub spin: f64,
    /// The pendulum's amplitude kept after [`SWING_SECONDS`] (1 = all).
    pub swing: f64,
}

/// Both scenes at `setting`, with the scene's settings `base` (its damping
/// and gravity; the setting's solver knobs).
pub fn measure(base: &WorldSettings, setting: &Setting) -> anyhow::Result<Retention> {
    let settings = WorldSettings {
        solver: setting.solver_settings(base.solver),
        ..*base
    };
    Ok(Retention {
        spin: spin_kept(&settings, setting.dt)?,
        swing: swing_kept(&settings, setting.dt)?,
    })
}

fn steps(seconds: f64, dt: f64) -> u64 {
    ((seconds / dt).round() as u64).max(1)
}

/// The free box's `|L|` after [`SPIN_SECONDS`] over its start.
pub fn spin_kept(settings: &WorldSettings, dt: f64) -> anyhow::Result<f64> {
    let settings = WorldSettings {
        gravity: DVec3::ZERO,
        ..*settings
    };
    let mut world = World::new(settings, dt)?;
    world.add_box(
        DVec3::ZERO,
        DVec3::new(0.3, 0.2, 0.1),
        DQuat::IDENTITY,
        1.0,
        Material::default(),
    )?;
    let axis = DVec3::new(0.2, 1.0, 0.1).normalize();
    let ids: Vec<ParticleId> = (0..world.particle_count())
        .map(|i| ParticleId(i as u32))
        .collect();
    for &id in &ids {
        let r = world.position(id)?;
        world.set_velocity(id, (axis * SPIN).cross(r))?;
    }
    let start = angular_momentum(&world, &ids)?.length();
    for _ in 0..steps(SPIN_SECONDS, dt) {
        world.step();
    }
    Ok(angular_momentum(&world, &ids)?.length() / start)
}

/// `Σ m (p - c) × v` about the centre of mass (the box's masses are equal).
fn angular_momentum(world: &World, ids: &[ParticleId]) -> anyhow::Result<DVec3> {
    let mut centre = DVec3::ZERO;
    for &id in ids {
        centre += world.position(id)?;
    }
    centre /= ids.len() as f64;
    let mass = 1.0 / ids.len() as f64;
    let mut l = DVec3::ZERO;
    for &id in ids {
        l += mass * (world.position(id)? - centre).cross(world.velocity_now(id)?);
    }
    Ok(l)
}

/// The pendulum's amplitude after [`SWING_SECONDS`] over 60°.
pub fn swing_kept(settings: &WorldSettings, dt: f64) -> anyhow::Result<f64> {
    let g = if settings.gravity.length() > 0.0 {
        settings.gravity.length()
    } else {
        9.81
    };
    let settings = WorldSettings {
        gravity: DVec3::new(0.0, -g, 0.0),
        ..*settings
    };
    let mut world = World::new(settings, dt)?;
    let pivot = world.add_particle(ParticleDesc::new(DVec3::ZERO, 0.0))?;
    let start = DVec3::new(FRAC_PI_3.sin(), -FRAC_PI_3.cos(), 0.0);
    let bob = world.add_particle(ParticleDesc::new(start, 1.0))?;
    world.add_distance(pivot, bob, Some(1.0))?;
    // A 60° swing of a 1 m pendulum takes 1.073 small-swing periods; the
    // window holds one whole swing, both sides, a little more.
    let window = 1.2 * 1.073 * TAU / g.sqrt();
    let total = steps(SWING_SECONDS, dt);
    let mut largest = 0.0f64;
    for n in 1..=total {
        world.step();
        if (total - n) as f64 * dt <= window {
            let p = world.position(bob)?;
            largest = largest.max(p.x.atan2(-p.y).abs());
        }
    }
    Ok(largest / FRAC_PI_3)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_still_pendulum_keeps_its_swing_and_the_rotation_loss_rises_with_the_step() {
        let settings = WorldSettings::default();
        // At a small step the swing is nearly all kept.
        let fine = swing_kept(&settings, 1.0 / 2000.0).expect("runs");
        assert!(fine > 0.95 && fine <= 1.0 + 1e-6, "{fine}");
        // The spin's loss is the projection's: 1 / sqrt(1 + 1.8 h w^2 t)
        // (docs/TRADEOFF.md) at 60 Hz, one substep: 38%.
        let kept = spin_kept(&settings, 1.0 / 60.0).expect("runs");
        let fit = 1.0 / (1.0 + 1.8 / 60.0 * SPIN * SPIN * SPIN_SECONDS).sqrt();
        assert!((kept - fit).abs() < 0.02, "{kept} against {fit}");
    }
}
