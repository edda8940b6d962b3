//! [`Scene`]: a checked scene, with particle names resolved to ids, ready to
//! [`Scene::build`] into a [`quiver_physics::World`] as many times as needed.

use std::collections::BTreeMap;

use glam::DVec3;

use super::model_bodies::{AvatarTemplate, SceneBody, SceneCollider};
use quiver_physics::PhysicsError;
use quiver_physics::collision::CollisionSettings;
use quiver_physics::{ParticleDesc, ParticleId};
use quiver_physics::{SleepSettings, SolverSettings, WorldSettings, validate_dt};

/// A particle of a scene and its optional name.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneParticle {
    pub name: Option<String>,
    pub desc: ParticleDesc,
}

/// A particle a constraint or spring names: one of the file's `[[particle]]`
/// tables (its id is its index), or one a `[[body]]` makes, known by its
/// index among that body's particles until the bodies are built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParticleSlot {
    File(ParticleId),
    /// Particle `index` of `body` (its index among the scene's bodies).
    Body {
        body: usize,
        index: u32,
    },
}

impl std::fmt::Display for ParticleSlot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ParticleSlot::File(id) => write!(f, "particle {}", id.0),
            ParticleSlot::Body { body, index } => write!(f, "particle {index} of body[{body}]"),
        }
    }
}

/// A hard constraint of a scene. Its particles are [`ParticleSlot`]s as
/// parsed, and ids (`P = ParticleId`) once the bodies they name are built.
#[derive(Clone, Debug, PartialEq)]
pub enum SceneConstraint<P = ParticleId> {
    /// `|a - b| = length`; `None` keeps the distance they start at.
    Distance {
        a: P,
        b: P,
        length: Option<f64>,
    },
    /// `|a - b| >= length`.
    MinDistance {
        a: P,
        b: P,
        length: Option<f64>,
    },
    /// `|a - b| <= length`.
    MaxDistance {
        a: P,
        b: P,
        length: Option<f64>,
    },
    /// `particle` held at `position` (where it starts when `None`).
    Pin {
        particle: P,
        position: Option<DVec3>,
    },
    /// `particles` (every particle when `None`) kept on the side `normal` points to.
    Plane {
        point: DVec3,
        normal: DVec3,
        particles: Option<Vec<P>>,
    },
    /// The angle at `b` between `b→a` and `b→c` within `[min, max]`, in radians.
    Angle {
        a: P,
        b: P,
        c: P,
        min: f64,
        max: f64,
    },
    Coplanar {
        particles: Vec<P>,
    },
    Collinear {
        particles: Vec<P>,
    },
    /// `particles` keep the volume of `triangles` plus `tetrahedra` (rest
    /// volume `volume`, or the starting volume when `None`).
    Volume {
        particles: Vec<P>,
        triangles: Vec<[P; 3]>,
        tetrahedra: Vec<[P; 4]>,
        volume: Option<f64>,
    },
}

impl<P> SceneConstraint<P> {
    /// The same constraint with each particle mapped by `f`, which is given
    /// the particle and its key in the constraint's table (`a`, `particles[2]`,
    /// `triangles[0][1]`), so a refusal can name it.
    pub(crate) fn try_map<Q, E>(
        &self,
        mut f: impl FnMut(&P, &str) -> Result<Q, E>,
    ) -> Result<SceneConstraint<Q>, E> {
        let f = &mut f;
        Ok(match self {
            SceneConstraint::Distance { a, b, length } => SceneConstraint::Distance {
                a: f(a, "a")?,
                b: f(b, "b")?,
                length: *length,
            },
            SceneConstraint::MinDistance { a, b, length } => SceneConstraint::MinDistance {
                a: f(a, "a")?,
                b: f(b, "b")?,
                length: *length,
            },
            SceneConstraint::MaxDistance { a, b, length } => SceneConstraint::MaxDistance {
                a: f(a, "a")?,
                b: f(b, "b")?,
                length: *length,
            },
            SceneConstraint::Pin { particle, position } => SceneConstraint::Pin {
                particle: f(particle, "particle")?,
                position: *position,
            },
            SceneConstraint::Plane {
                point,
                normal,
                particles,
            } => SceneConstraint::Plane {
                point: *point,
                normal: *normal,
                particles: match particles {
                    Some(ps) => Some(map_list(f, "particles", ps)?),
                    None => None,
                },
            },
            SceneConstraint::Angle { a, b, c, min, max } => SceneConstraint::Angle {
                a: f(a, "a")?,
                b: f(b, "b")?,
                c: f(c, "c")?,
                min: *min,
                max: *max,
            },
            SceneConstraint::Coplanar { particles } => SceneConstraint::Coplanar {
                particles: map_list(f, "particles", particles)?,
            },
            SceneConstraint::Collinear { particles } => SceneConstraint::Collinear {
                particles: map_list(f, "particles", particles)?,
            },
            SceneConstraint::Volume {
                particles,
                triangles,
                tetrahedra,
                volume,
            } => SceneConstraint::Volume {
                particles: map_list(f, "particles", particles)?,
                triangles: map_cells(f, "triangles", triangles)?,
                tetrahedra: map_cells(f, "tetrahedra", tetrahedra)?,
                volume: *volume,
            },
        })
    }
}

/// `ps` mapped by `f`, each named `key[k]`.
fn map_list<P, Q, E>(
    f: &mut impl FnMut(&P, &str) -> Result<Q, E>,
    key: &str,
    ps: &[P],
) -> Result<Vec<Q>, E> {
    ps.iter()
        .enumerate()
        .map(|(k, p)| f(p, &format!("{key}[{k}]")))
        .collect()
}

/// Triangles or tetrahedra mapped by `f`, each corner named `key[k][corner]`.
fn map_cells<P, Q, E, const N: usize>(
    f: &mut impl FnMut(&P, &str) -> Result<Q, E>,
    key: &str,
    cells: &[[P; N]],
) -> Result<Vec<[Q; N]>, E> {
    let mut out = Vec::with_capacity(cells.len());
    for (k, cell) in cells.iter().enumerate() {
        let mut mapped = Vec::with_capacity(N);
        for (corner, p) in cell.iter().enumerate() {
            mapped.push(f(p, &format!("{key}[{k}][{corner}]"))?);
        }
        // `N` in, `N` out: the conversion cannot fail.
        match <[Q; N]>::try_from(mapped) {
            Ok(cell) => out.push(cell),
            Err(_) => unreachable!("a cell of {N} corners maps to {N}"),
        }
    }
    Ok(out)
}

/// A `[[spring]]`, its ends as parsed (see [`ParticleSlot`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneSpring {
    pub a: ParticleSlot,
    pub b: ParticleSlot,
    pub stiffness: f64,
    pub damping: f64,
    pub length: Option<f64>,
}

/// A scene: world settings, named particles, constraints, springs, bodies,
/// static colliders, collision and sleep settings and an optional avatar
/// template.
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
    pub(crate) constraints: Vec<SceneConstraint<ParticleSlot>>,
    pub(crate) springs: Vec<SceneSpring>,
    pub(crate) bodies: Vec<SceneBody>,
    pub(crate) colliders: Vec<SceneCollider>,
    pub(crate) collision: CollisionSettings,
    pub(crate) sleep: SleepSettings,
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

    pub fn constraints(&self) -> &[SceneConstraint<ParticleSlot>] {
        &self.constraints
    }

    pub fn springs(&self) -> &[SceneSpring] {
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

    /// `[sleep]` onto the defaults.
    pub fn sleep(&self) -> &SleepSettings {
        &self.sleep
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
