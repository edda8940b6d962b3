//! [`Scene::build`]: a checked scene into a [`World`], each engine refusal
//! mapped back to the field of the file that caused it.

use super::SceneError;
use super::model::{ParticleSlot, Scene, SceneConstraint};
use super::particle_ref::built_id;
use super::resolve::what;
use quiver_physics::World;
use quiver_physics::{PhysicsError, SpringDesc};

impl Scene {
    /// Builds the world: every particle (ids in file order); the collision
    /// and sleep settings, the static colliders and the bodies (their
    /// particles after the file's own); then the constraints and the springs
    /// in file order, so that they may name a body's particles.
    pub fn build(&self) -> Result<World, SceneError> {
        let source = self.source.as_str();
        let mut world = World::new(self.settings, self.dt)
            .map_err(|e| SceneError::physics(source, format!("world.{}", what(&e)), &e))?;
        for (i, p) in self.particles.iter().enumerate() {
            // Checked when the scene was parsed; kept for the TooMany limit.
            world
                .add_particle(p.desc)
                .map_err(|e| SceneError::physics(source, format!("particle[{i}]"), &e))?;
        }
        let made = super::body_build::build_all(&mut world, source, self)?;
        let id = |path: &str, slot: &ParticleSlot, key: &str| {
            built_id(*slot, &self.bodies, &made)
                .map_err(|reason| SceneError::at(source, format!("{path}.{key}"), reason))
        };
        for (i, c) in self.constraints.iter().enumerate() {
            let path = format!("constraint[{i}]");
            let c = c.try_map(|slot, key| id(&path, slot, key))?;
            add_constraint(&mut world, &c)
                .map_err(|(field, e)| SceneError::physics(source, format!("{path}.{field}"), &e))?;
        }
        for (i, s) in self.springs.iter().enumerate() {
            let path = format!("spring[{i}]");
            let desc = SpringDesc {
                a: id(&path, &s.a, "a")?,
                b: id(&path, &s.b, "b")?,
                stiffness: s.stiffness,
                damping: s.damping,
                length: s.length,
            };
            world.add_spring(desc).map_err(|e| {
                let field = match what(&e) {
                    "spring stiffness" => "stiffness",
                    "spring damping" => "damping",
                    "spring length" => "length",
                    _ => "a",
                };
                SceneError::physics(source, format!("{path}.{field}"), &e)
            })?;
        }
        Ok(world)
    }
}

/// Maps an engine error to the field named by its `what` in `fields`, else `fallback`.
fn blame(
    fields: &'static [(&'static str, &'static str)],
    fallback: &'static str,
) -> impl Fn(PhysicsError) -> (&'static str, PhysicsError) {
    move |e| {
        let w = what(&e);
        let field = fields
            .iter()
            .find(|(name, _)| *name == w)
            .map_or(fallback, |(_, field)| *field);
        (field, e)
    }
}

/// Adds one constraint; on refusal, the key of the constraint's table to blame.
fn add_constraint(
    world: &mut World,
    c: &SceneConstraint,
) -> Result<(), (&'static str, PhysicsError)> {
    // Ends were checked distinct at parse time, so a pair can only refuse its length.
    match c {
        SceneConstraint::Distance { a, b, length } => world
            .add_distance(*a, *b, *length)
            .map(drop)
            .map_err(blame(&[], "length")),
        SceneConstraint::MinDistance { a, b, length } => world
            .add_min_distance(*a, *b, *length)
            .map(drop)
            .map_err(blame(&[], "length")),
        SceneConstraint::MaxDistance { a, b, length } => world
            .add_max_distance(*a, *b, *length)
            .map(drop)
            .map_err(blame(&[], "length")),
        SceneConstraint::Pin { particle, position } => world
            .add_pin(*particle, *position)
            .map(drop)
            .map_err(blame(&[("pin target", "position")], "particle")),
        SceneConstraint::Plane {
            point,
            normal,
            particles,
        } => world
            .add_plane(*point, *normal, particles.as_deref())
            .map(drop)
            .map_err(blame(
                &[("plane point", "point"), ("plane normal", "normal")],
                "normal",
            )),
        SceneConstraint::Angle { a, b, c, min, max } => world
            .add_angle(*a, *b, *c, *min, *max)
            .map(drop)
            .map_err(blame(&[("angle max", "max")], "min")),
        SceneConstraint::Coplanar { particles } => world
            .add_coplanar(particles)
            .map(drop)
            .map_err(blame(&[], "particles")),
        SceneConstraint::Collinear { particles } => world
            .add_collinear(particles)
            .map(drop)
            .map_err(blame(&[], "particles")),
        SceneConstraint::Volume {
            particles,
            triangles,
            tetrahedra,
            volume,
        } => {
            // A derived rest volume that is not positive is the mesh's fault.
            let shape = if volume.is_some() {
                "volume"
            } else if !triangles.is_empty() {
                "triangles"
            } else if !tetrahedra.is_empty() {
                "tetrahedra"
            } else {
                "particles"
            };
            world
                .add_volume(particles, triangles, tetrahedra, *volume)
                .map(drop)
                .map_err(blame(&[("rest volume", "volume")], shape))
        }
    }
}
