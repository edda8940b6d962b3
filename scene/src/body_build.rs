//! Building `[collision]`, `[sleep]`, `[[collider]]` and `[[body]]` into a world, each
//! engine or builder refusal mapped back to the key that caused it.

use std::ops::Range;

use super::SceneError;
use super::model_bodies::{BodySpec, SceneBody};
use super::resolve::what;
use quiver_physics::PhysicsError;
use quiver_physics::World;
use quiver_physics::builders;
use quiver_physics::{DVec3, ParticleId};

/// The key of a `[[body]]` to blame for a builder's refusal (by the refused
/// value's name, or the kind of constraint refused); `None`: the table as a whole.
fn blame(error: &PhysicsError) -> Option<&'static str> {
    const BY_VALUE: &[(&str, &str)] = &[
        ("body mass", "mass"),
        ("particle mass", "mass"),
        ("particle radius", "particle_radius"),
        ("particle position", "position"),
        ("particle velocity", "velocity"),
        ("particle speed", "velocity"),
        ("velocity", "velocity"),
        ("rope start", "start"),
        ("rope end", "end"),
        ("rope segments", "segments"),
        ("rope slack", "slack"),
        ("cloth origin", "origin"),
        ("cloth columns", "columns"),
        ("cloth rows", "rows"),
        ("cloth spacing", "spacing"),
        ("cloth direction", "along"),
        ("box center", "position"),
        ("box half extents", "half_extents"),
        ("tetrahedron size", "size"),
        ("convex centre", "position"),
        ("sphere radius", "radius"),
        ("ragdoll position", "position"),
        ("ragdoll height", "height"),
        ("ragdoll joint angle", "min_joint_angle"),
        ("balloon centre", "position"),
        ("balloon radius", "radius"),
        ("balloon subdivisions", "subdivisions"),
        ("balloon particle radius", "particle_radius"),
        ("balloon pressure", "pressure"),
        ("balloon slack", "slack"),
        ("deformation damping", "deformation_damping"),
        ("soft box centre", "position"),
        ("soft box half extents", "half_extents"),
        ("soft box particle radius", "particle_radius"),
        ("spring stiffness", "stiffness"),
        ("spring damping", "damping"),
        ("pile count", "count"),
        ("pile radius", "radius"),
        ("pile half width", "half_width"),
        ("pile wall height", "wall_height"),
        ("pyramid base", "position"),
        ("pyramid levels", "levels"),
        ("pyramid box size", "size"),
        ("pyramid gap", "gap"),
        ("cubes centre", "position"),
        ("cube count", "count"),
        ("cube size", "size"),
        ("cube spacing", "spacing"),
        ("cube height", "height"),
        ("cube tilt", "max_tilt"),
    ];
    const BY_KIND: &[(&str, &str)] = &[
        ("rope", "end"),
        ("cloth", "along"),
        ("box", "half_extents"),
        ("rigid body", "points"),
        ("soft box", "half_extents"),
        ("pile", "half_width"),
    ];
    match error {
        PhysicsError::InvalidConstraint { kind, .. } => BY_KIND
            .iter()
            .find(|(k, _)| k == kind)
            .map(|(_, field)| *field),
        _ => BY_VALUE
            .iter()
            .find(|(w, _)| *w == what(error))
            .map(|(_, field)| *field),
    }
}

/// Builds one body; returns the particles it made.
fn build_body(world: &mut World, body: &SceneBody) -> Result<Vec<ParticleId>, PhysicsError> {
    let first = world.particle_count();
    let name = body.name.clone();
    let material = body.material;
    match &body.spec {
        BodySpec::Rope(desc) => drop(builders::rope_body(world, desc, name)?),
        BodySpec::Cloth(desc) => drop(builders::cloth_body(world, desc, name)?),
        BodySpec::Box {
            centre,
            half_extents,
            rotation,
            mass,
        } => {
            let id = world.add_box(*centre, *half_extents, *rotation, *mass, material)?;
            builders::name_body(world, id, name);
        }
        BodySpec::Tetrahedron {
            centre,
            size,
            rotation,
            mass,
        } => {
            let id = builders::tetrahedron(world, *centre, *size, *rotation, *mass, material)?;
            builders::name_body(world, id, name);
        }
        BodySpec::Convex {
            centre,
            points,
            rotation,
            mass,
        } => {
            let id = builders::convex(world, *centre, points, *rotation, *mass, material)?;
            builders::name_body(world, id, name);
        }
        BodySpec::Sphere {
            centre,
            radius,
            mass,
        } => drop(builders::sphere(
            world, *centre, *radius, *mass, material, name,
        )?),
        BodySpec::Ragdoll(desc) => drop(builders::ragdoll(world, desc, name)?),
        BodySpec::Balloon(desc) => drop(builders::balloon(world, desc, name)?),
        BodySpec::SoftBox(desc) => drop(builders::soft_box(world, desc, name)?),
        BodySpec::SoftBalloon(desc, springs) => {
            drop(builders::soft_balloon(world, desc, *springs, name)?)
        }
        BodySpec::Pile(desc) => drop(builders::sphere_pile(world, desc, name)?),
        BodySpec::Pyramid(desc) => drop(builders::pyramid(world, desc, name.as_deref())?),
        BodySpec::Cubes(desc) => drop(builders::cubes(world, desc, name.as_deref())?),
    }
    let made: Vec<ParticleId> = (first..world.particle_count())
        .map(|i| ParticleId(i as u32))
        .collect();
    let spin = body
        .angular_velocity
        .map(|w| (w, movable_centre(world, &made)));
    for &p in &made {
        world.set_material(p, material)?;
        let mut v = body.velocity;
        if let Some((w, centre)) = spin {
            let r = world.position(p)? - centre;
            v = Some(v.unwrap_or(DVec3::ZERO) + w.cross(r));
        }
        if let Some(v) = v {
            world.set_velocity(p, v)?;
        }
    }
    Ok(made)
}

/// The mass-weighted centre of the movable ones among `particles` (the
/// origin when none is movable: then nothing spins).
fn movable_centre(world: &World, particles: &[ParticleId]) -> DVec3 {
    let (p, w) = (
        world.particles().positions(),
        world.particles().inverse_masses(),
    );
    let (sum, mass) = particles
        .iter()
        .map(|id| id.index())
        .filter(|&i| w[i] > 0.0)
        .fold((DVec3::ZERO, 0.0), |(s, m), i| {
            (s + p[i] / w[i], m + 1.0 / w[i])
        });
    if mass > 0.0 { sum / mass } else { DVec3::ZERO }
}

/// Adds the scene's collision and sleep settings, colliders and bodies to
/// `world`; returns the ids of the particles each body made.
pub(super) fn build_all(
    world: &mut World,
    source: &str,
    scene: &super::Scene,
) -> Result<Vec<Range<u32>>, SceneError> {
    world.set_collision_settings(scene.collision).map_err(|e| {
        let key = match what(&e) {
            "restitution threshold" => "restitution_threshold",
            "stack mass scaling" => "stack_mass_scaling",
            _ => "margin",
        };
        SceneError::physics(source, format!("collision.{key}"), &e)
    })?;
    // Checked when the scene was parsed.
    world
        .set_sleep_settings(scene.sleep)
        .map_err(|e| SceneError::physics(source, "sleep", &e))?;
    for (i, c) in scene.colliders.iter().enumerate() {
        world
            .add_collider(c.shape, c.material)
            .map_err(|e| SceneError::physics(source, format!("collider[{i}]"), &e))?;
    }
    let mut made = Vec::with_capacity(scene.bodies.len());
    for (i, body) in scene.bodies.iter().enumerate() {
        let ids = build_body(world, body).map_err(|e| {
            let field = match blame(&e) {
                Some(key) => format!("body[{i}].{key}"),
                None => format!("body[{i}]"),
            };
            SceneError::physics(source, field, &e)
        })?;
        // A body's particles are consecutive: it adds them all, and nothing else does meanwhile.
        made.push(ids.first().map_or(0, |p| p.0)..ids.last().map_or(0, |p| p.0 + 1));
    }
    Ok(made)
}
