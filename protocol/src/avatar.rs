//! Player avatars: how an input moves one. Shared by the server (authority)
//! and the client (prediction), so both apply an input identically.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::datagram::Input;
use quiver_physics::ParticleId;
use quiver_physics::PhysicsError;
use quiver_physics::World;

const UP: DVec3 = DVec3::Y;

/// What an avatar is and how strongly inputs push it (sent in `Welcome`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AvatarSpec {
    pub radius: f64,
    pub mass: f64,
    /// Force at full input (N).
    pub move_force: f64,
    /// Horizontal speed the movement force cannot push beyond (m/s).
    pub max_speed: f64,
    /// Upward speed a jump gives (m/s).
    pub jump_speed: f64,
    /// How far a grab reaches from the avatar's surface (m).
    pub grab_reach: f64,
    /// Pull of a grab (N per m of separation, capped at `move_force`).
    pub grab_stiffness: f64,
}

impl Default for AvatarSpec {
    fn default() -> Self {
        Self {
            radius: 0.4,
            mass: 70.0,
            move_force: 1400.0,
            max_speed: 6.0,
            jump_speed: 5.0,
            grab_reach: 0.6,
            grab_stiffness: 600.0,
        }
    }
}

/// Per-player state kept between inputs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AvatarControl {
    pub jump_held: bool,
    /// The particle being grabbed, while the grab is held.
    pub grabbed: Option<ParticleId>,
}

/// Applies one tick of `input` to avatar `id`: a horizontal force toward the
/// wanted direction (none beyond `max_speed`), a jump on the press when
/// supported, a grab pulling the nearest grabbable particle (`grab_target`).
pub fn apply_input(
    world: &mut World,
    id: ParticleId,
    input: &Input,
    control: &mut AvatarControl,
    spec: &AvatarSpec,
    grab_target: &dyn Fn(&World, ParticleId) -> Option<ParticleId>,
) -> Result<(), PhysicsError> {
    let wanted = input.sanitized_movement() * DVec3::new(1.0, 0.0, 1.0);
    let velocity = world.velocity(id)?;
    if wanted.length_squared() > 0.0 {
        let direction = wanted.normalize();
        if velocity.dot(direction) < spec.max_speed {
            world.apply_force(id, wanted * spec.move_force)?;
        }
    }
    if input.jump
        && !control.jump_held
        && world.is_supported(id, UP)?
        && velocity.y < spec.jump_speed
    {
        world.apply_impulse(id, UP * ((spec.jump_speed - velocity.y) * spec.mass))?;
    }
    control.jump_held = input.jump;
    if input.grab {
        if control.grabbed.is_none() {
            control.grabbed = grab_target(world, id);
        }
        if let Some(target) = control.grabbed {
            let offset = world.position(id)? - world.position(target)?;
            let pull = offset * spec.grab_stiffness;
            let pull = if pull.length() > spec.move_force {
                pull.normalize() * spec.move_force
            } else {
                pull
            };
            world.apply_force(target, pull)?;
            world.apply_force(id, -pull)?;
        }
    } else {
        control.grabbed = None;
    }
    Ok(())
}

/// The nearest movable particle within reach of avatar `id` for which
/// `grabbable` holds.
pub fn nearest_grabbable(
    world: &World,
    id: ParticleId,
    spec: &AvatarSpec,
    grabbable: &dyn Fn(ParticleId) -> bool,
) -> Option<ParticleId> {
    let particles = world.particles();
    let here = particles.positions()[id.index()];
    let mut best: Option<(f64, ParticleId)> = None;
    for (i, (p, w)) in particles
        .positions()
        .iter()
        .zip(particles.inverse_masses())
        .enumerate()
    {
        let other = ParticleId(i as u32);
        if *w == 0.0 || other == id || !grabbable(other) {
            continue;
        }
        let gap = (*p - here).length() - spec.radius - particles.radii()[i];
        if gap <= spec.grab_reach && best.is_none_or(|(g, _)| gap < g) {
            best = Some((gap, other));
        }
    }
    best.map(|(_, p)| p)
}
