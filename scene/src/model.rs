//! [`Scene`]: a checked scene, with particle names resolved to ids, ready to
//! [`Scene::build`] into a [`quiver_physics::World`] as many times as needed.

use std::collections::BTreeMap;

use glam::DVec3;

use super::model_bodies::{AvatarTemplate, SceneBody, SceneCollider};
use quiver_physics::PhysicsError;
use quiver_physics::SpringDesc;
use quiver_physics::collision::CollisionSettings;
use quiver_physics::{ParticleDesc, ParticleId};
use quiver_physics::{SolverSettings, WorldSettings, validate_dt};

/// A particle of a scene and its optional name.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneParticle {
    pub name: Option<String>,
    pub desc: ParticleDesc,
}

/// A hard constraint of a scene, with particles as ids (their index in the
/// scene's particle list, which is also their id in the built world).
#[derive(Clone, Debug, PartialEq)]
pub enum SceneConstraint {
    /// `|a - b| = length`; `None` keeps the distance they start at.
    Distance {
        a: ParticleId,
        b: ParticleId,
        length: Option<f64>,
    },
    /// `|a - b| >= length`.
    MinDistance {
        a: ParticleId,
        b: ParticleId,
        length: Option<f64>,
    },
    /// `|a - b| <= length`.
    MaxDistance {
        a: ParticleId,
        b: ParticleId,
        length: Option<f64>,
    },
    /// `particle` held at `position` (where it starts when `None`).
    Pin {
        particle: ParticleId,
        position: Option<DVec3>,
    },
    /// `particles` (every particle when `None`) kept on the side `normal` points to.
    Plane {
        point: DVec3,
        normal: DVec3,
        particles: Option<Vec<ParticleId>>,
    },
    /// The angle at `b` between `b→a` and `b→c` within `[min, max]`, in radians.
    Angle {
        a: ParticleId,
        b: ParticleId,
        c: ParticleId,
        min: f64,
        max: f64,
    },
    Coplanar {
        particles: Vec<ParticleId>,
    },
    Collinear {
        particles: Vec<ParticleId>,
    },
    /// `particles` keep the volume of `triangles` plus `tetrahedra` (rest
    /// volume `volume`, or the starting volume when `None`).
    Volume {
        particles: Vec<ParticleId>,
        triangles: Vec<[ParticleId; 3]>,
        tetrahedra: Vec<[ParticleId; 4]>,
        volume: Option<f64>,
    },
}

/// A scene: world settings, named particles, constraints, springs, bodies,
/// static colliders, collision settings and an optional avatar template.
///
/// Made by [`Scene::from_str`] or [`Scene::load`], which check everything that
/// does not need the engine (keys, names, indices, angle ranges); the engine's
/// own checks run in [`Scene::build`], and both report a [`super::SceneError`].
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub(crate) source: String,
    pub(crate) name: Option<String>,
    pub(crate) description: Option<String>,
    pub(crate) settings: WorldSettings,
    pub(crate) dt: f64,
    pub(crate) particles: Vec<SceneParticle>,
    pub(crate) names: BTreeMap<String, ParticleId>,
    pub(crate) constraints: Vec<SceneConstraint>,
    pub(crate) springs: Vec<SpringDesc>,
    pub(crate) bodies: Vec<SceneBody>,
    pub(crate) colliders: Vec<SceneCollider>,
    pub(crate) collision: CollisionSettings,
    pub(crate) avatar: Option<AvatarTemplate>,
    /// `[network] interest_radius` (m).
    pub(crate) interest_radius: Option<f64>,
}

impl Scene {
    /// Where the scene came from: a file path or a built-in name.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// `world.name`, when the file gives one.
    pub fn name(&self) -> Option<&str> {
        self.name.as_deref()
    }

    /// `world.description`, when the file gives one.
    pub fn description(&self) -> Option<&str> {
        self.description.as_deref()
    }

    pub fn settings(&self) -> &WorldSettings {
        &self.settings
    }

    /// The step the scene asks for, in seconds.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The same scene stepped with `solver` at `dt`, refused like
    /// [`quiver_physics::World::set_solver`] and [`quiver_physics::World::set_dt`]. For tools that
    /// compare steps (`quiver-server tradeoff`): every particle's history is
    /// made for its own `h` from the start, whatever the world's `dt_correction`.
    pub fn with_stepping(&self, solver: SolverSettings, dt: f64) -> Result<Scene, PhysicsError> {
        solver.validate()?;
        let mut scene = self.clone();
        scene.dt = validate_dt(dt)?;
        scene.settings.solver = solver;
        Ok(scene)
    }

    pub fn particles(&self) -> &[SceneParticle] {
        &self.particles
    }

    pub fn particle_count(&self) -> usize {
        self.particles.len()
    }

    pub fn constraints(&self) -> &[SceneConstraint] {
        &self.constraints
    }

    pub fn springs(&self) -> &[SpringDesc] {
        &self.springs
    }

    /// The `[[body]]` tables, in file order.
    pub fn bodies(&self) -> &[SceneBody] {
        &self.bodies
    }

    /// The `[[collider]]` tables, in file order.
    pub fn colliders(&self) -> &[SceneCollider] {
        &self.colliders
    }

    /// `[collision]` onto the defaults.
    pub fn collision(&self) -> &CollisionSettings {
        &self.collision
    }

    /// The player avatar template, when the scene has an `[avatar]` table.
    pub fn avatar(&self) -> Option<&AvatarTemplate> {
        self.avatar.as_ref()
    }

    /// `[network] interest_radius`, when the file gives one: beyond it a
    /// server sends a player the world rarely (0: never limits).
    pub fn interest_radius(&self) -> Option<f64> {
        self.interest_radius
    }

    /// Every named particle and its id, in name order.
    pub fn particle_names(&self) -> impl Iterator<Item = (&str, ParticleId)> {
        self.names.iter().map(|(name, &id)| (name.as_str(), id))
    }

    /// The id of the particle called `name`.
    pub fn particle_id(&self, name: &str) -> Option<ParticleId> {
        self.names.get(name).copied()
    }

    /// The name of particle `id`, when it has one.
    pub fn particle_name(&self, id: ParticleId) -> Option<&str> {
        self.particles.get(id.index())?.name.as_deref()
    }

    /// The scene's static part only: settings, colliders, collision settings
    /// and the avatar template, without particles, constraints, springs or
    /// bodies. A client predicting only its own avatar builds this.
    pub fn static_only(&self) -> Scene {
        Scene {
            particles: Vec::new(),
            names: BTreeMap::new(),
            constraints: Vec::new(),
            springs: Vec::new(),
            bodies: Vec::new(),
            ..self.clone()
        }
    }
}
