//! Static colliders, materials and collision groups.

use super::World;
use crate::collision::CollisionSettings;
use crate::constraints::contact::StaticContactSet;
use crate::error::{PhysicsError, in_range};
use crate::material::Material;
use crate::particles::ParticleId;
use crate::shapes::Shape;

/// A stable handle to a static collider.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ColliderId(pub u32);

impl World {
    /// Adds static geometry that every movable particle collides with.
    pub fn add_collider(
        &mut self,
        shape: Shape,
        material: Material,
    ) -> Result<ColliderId, PhysicsError> {
        let shape = shape.validated()?;
        material.validate()?;
        let statics = self
            .constraints
            .static_contact
            .get_or_insert_with(StaticContactSet::default);
        statics.colliders.push((shape, material));
        let id = ColliderId((statics.colliders.len() - 1) as u32);
        self.invalidate();
        Ok(id)
    }

    /// Gives a particle a surface material (default: μs 0.5, μk 0.4, e 0).
    pub fn set_material(
        &mut self,
        particle: ParticleId,
        material: Material,
    ) -> Result<(), PhysicsError> {
        let index = self.particles.check(particle)?;
        material.validate()?;
        let state = &mut self.collision;
        if state.materials.is_empty() {
            state.materials.push(Material::default());
        }
        let slot = match state.materials.iter().position(|m| *m == material) {
            Some(slot) => slot,
            None => {
                if state.materials.len() >= usize::from(u16::MAX) {
                    return Err(PhysicsError::TooMany {
                        what: "distinct materials",
                        limit: usize::from(u16::MAX),
                    });
                }
                state.materials.push(material);
                state.materials.len() - 1
            }
        };
        let count = self.particles.len();
        state.material.get_or_insert_with(|| vec![0; count])[index] = slot as u16;
        Ok(())
    }

    /// Puts a particle in a collision group: particles of one non-zero group do
    /// not collide with each other (the particles of one rigid body, say).
    pub fn set_collision_group(
        &mut self,
        particle: ParticleId,
        group: u32,
    ) -> Result<(), PhysicsError> {
        let index = self.particles.check(particle)?;
        let count = self.particles.len();
        self.collision.group.get_or_insert_with(|| vec![0; count])[index] = group;
        Ok(())
    }

    pub fn collision_settings(&self) -> &CollisionSettings {
        &self.collision.settings
    }

    pub fn set_collision_settings(
        &mut self,
        settings: CollisionSettings,
    ) -> Result<(), PhysicsError> {
        in_range(
            "collision margin",
            settings.margin,
            0.0,
            10.0,
            "0 to 10 (fraction of the contact distance)",
        )?;
        in_range(
            "restitution threshold",
            settings.restitution_threshold,
            0.0,
            1.0e3,
            "0 to 1000 m/s",
        )?;
        in_range(
            "stack mass scaling",
            settings.stack_mass_scaling,
            0.0,
            1.0e3,
            "0 (off) to 1000 per metre",
        )?;
        self.collision.settings = settings;
        self.invalidate();
        Ok(())
    }

    /// Whether a particle rests on something below it (along `up`): a static
    /// collider, another sphere, or a rigid body's face, in the last substep.
    pub fn is_supported(
        &self,
        particle: ParticleId,
        up: glam::DVec3,
    ) -> Result<bool, PhysicsError> {
        let i = self.particles.check(particle)? as u32;
        let p = self.particles.position[i as usize];
        let threshold = 0.5;
        if let Some(statics) = &self.constraints.static_contact {
            for c in statics
                .contacts()
                .iter()
                .filter(|c| c.particle == i && c.depth > 0.0)
            {
                let (_, normal) = statics.colliders()[c.collider as usize].0.distance(p);
                if normal.dot(up) > threshold {
                    return Ok(true);
                }
            }
        }
        if let Some(contacts) = &self.constraints.contact {
            for c in contacts
                .contacts()
                .iter()
                .filter(|c| c.depth > 0.0 && (c.a == i || c.b == i))
            {
                let other = if c.a == i { c.b } else { c.a };
                let normal = crate::math::normalize_or(
                    p - self.particles.position[other as usize],
                    glam::DVec3::ZERO,
                );
                if normal.dot(up) > threshold {
                    return Ok(true);
                }
            }
        }
        if let Some(bodies) = &self.constraints.body_contact {
            // Supported when pushed up by a contact: on side `a` with the
            // normal up, or on side `b` with it down.
            let pushed_up = |c: &crate::constraints::contact::BodyContact| {
                let up_dot = c.normal.dot(up);
                (c.a.weighted().any(|(p, _)| p == i as usize) && up_dot > threshold)
                    || (c.b.weighted().any(|(p, _)| p == i as usize) && -up_dot > threshold)
            };
            if bodies
                .contacts()
                .iter()
                .any(|c| c.depth > 0.0 && pushed_up(c))
            {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// Keeps per-particle collision arrays as long as the particle arrays.
    pub(crate) fn grow_collision_arrays(&mut self) {
        if let Some(group) = &mut self.collision.group {
            group.push(0);
        }
        if let Some(material) = &mut self.collision.material {
            material.push(0);
        }
    }
}
