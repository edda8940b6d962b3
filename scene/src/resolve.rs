//! From TOML text to a checked [`Scene`]: parse (syntax and types, with the
//! field path of every error), then resolve particle names and indices, world
//! settings, particles and springs; constraints are in `constraint.rs`.

use std::collections::BTreeMap;

use glam::DVec3;

use super::SceneError;
use super::format::{ParticleRef, ParticleTable, SceneFile, SleepTable, SpringTable, WorldTable};
use super::model::{ParticleSlot, Scene, SceneParticle, SceneSpring};
use super::model_bodies::BodyInfo;
use quiver_physics::PhysicsError;
use quiver_physics::{ParticleDesc, ParticleId};
use quiver_physics::{SleepSettings, WorldSettings, validate_dt};

/// The default step when `world.dt` is absent: 60 steps per second.
pub const DEFAULT_DT: f64 = 1.0 / 60.0;

/// Parses and checks a scene; `source` names it in every error.
pub(crate) fn parse(text: &str, source: &str) -> Result<Scene, SceneError> {
    let file = deserialize(text, source)?;
    let (settings, dt) = world_settings(&file.world, source)?;
    let mut resolver = Resolver {
        source,
        names: BTreeMap::new(),
        count: file.particle.len(),
        bodies: Vec::new(),
    };
    let particles = file
        .particle
        .iter()
        .enumerate()
        .map(|(i, p)| resolver.particle(i, p))
        .collect::<Result<Vec<_>, _>>()?;
    let bodies = file
        .body
        .iter()
        .enumerate()
        .map(|(i, b)| resolver.body(i, b))
        .collect::<Result<Vec<_>, _>>()?;
    resolver.bodies = bodies.iter().map(BodyInfo::of).collect();
    let constraints = file
        .constraint
        .iter()
        .enumerate()
        .map(|(i, c)| resolver.constraint(i, c))
        .collect::<Result<Vec<_>, _>>()?;
    let springs = file
        .spring
        .iter()
        .enumerate()
        .map(|(i, s)| resolver.spring(i, s))
        .collect::<Result<Vec<_>, _>>()?;
    let colliders = file
        .collider
        .iter()
        .enumerate()
        .map(|(i, c)| resolver.collider(i, c))
        .collect::<Result<Vec<_>, _>>()?;
    let collision = resolver.collision(file.collision.as_ref());
    let sleep = sleep_settings(file.sleep.as_ref(), source)?;
    let avatar = file
        .avatar
        .as_ref()
        .map(|a| resolver.avatar(a))
        .transpose()?;
    let interest_radius = file.network.interest_radius;
    if let Some(radius) = interest_radius
        && !(radius.is_finite() && radius >= 0.0)
    {
        return Err(resolver.error(
            "network.interest_radius",
            format!("{radius} must be a non-negative number of metres"),
        ));
    }
    Ok(Scene {
        source: source.to_owned(),
        name: file.world.name.clone(),
        description: file.world.description.clone(),
        settings,
        dt,
        particles,
        names: resolver.names,
        constraints,
        springs,
        bodies,
        colliders,
        collision,
        sleep,
        avatar,
        interest_radius,
    })
}

/// TOML syntax and serde type errors, with the field path and line/column.
fn deserialize(text: &str, source: &str) -> Result<SceneFile, SceneError> {
    let toml_error = |field: Option<String>, error: &toml::de::Error, prefix: &str| {
        let e = SceneError::new(source, field, format!("{prefix}{}", error.message()));
        match error.span() {
            Some(span) => e.with_offset(text, span.start),
            None => e,
        }
    };
    let deserializer = toml::de::Deserializer::parse(text)
        .map_err(|e| toml_error(None, &e, "TOML syntax error: "))?;
    serde_path_to_error::deserialize(deserializer).map_err(|e| {
        let field = (e.path().iter().next().is_some()).then(|| e.path().to_string());
        toml_error(field, e.inner(), "")
    })
}

/// `[world]` onto the defaults, checked by the engine's own rules.
fn world_settings(world: &WorldTable, source: &str) -> Result<(WorldSettings, f64), SceneError> {
    let mut settings = WorldSettings::default();
    if let Some(g) = world.gravity {
        settings.gravity = DVec3::from_array(g);
    }
    if let Some(damping) = world.damping {
        settings.damping = damping;
    }
    if let Some(correction) = world.dt_correction {
        settings.dt_correction = correction;
    }
    let solver = &mut settings.solver;
    if let Some(v) = world.iterations {
        solver.iterations = v;
    }
    if let Some(v) = world.tolerance {
        solver.tolerance = v;
    }
    if let Some(v) = world.substeps {
        solver.substeps = v;
    }
    if let Some(v) = world.solver {
        solver.solver = v;
    }
    if let Some(v) = world.order {
        solver.order = v;
    }
    if let Some(v) = world.relaxation {
        solver.relaxation = v;
    }
    // The engine names each setting by its key in `[world]`.
    settings
        .validate()
        .map_err(|e| SceneError::physics(source, format!("world.{}", what(&e)), &e))?;
    let dt = world.dt.unwrap_or(DEFAULT_DT);
    validate_dt(dt).map_err(|e| SceneError::physics(source, "world.dt", &e))?;
    Ok((settings, dt))
}

/// `[sleep]` onto the defaults, checked by the engine's own rules.
fn sleep_settings(t: Option<&SleepTable>, source: &str) -> Result<SleepSettings, SceneError> {
    let mut settings = SleepSettings::default();
    if let Some(t) = t {
        settings.enabled = t.enabled.unwrap_or(settings.enabled);
        settings.velocity = t.velocity.unwrap_or(settings.velocity);
        settings.displacement = t.displacement.unwrap_or(settings.displacement);
        settings.time = t.time.unwrap_or(settings.time);
    }
    settings.validate().map_err(|e| {
        // "sleep velocity" is `sleep.velocity`, and so on.
        let key = what(&e).strip_prefix("sleep ").unwrap_or("velocity");
        SceneError::physics(source, format!("sleep.{key}"), &e)
    })?;
    Ok(settings)
}

/// The `what` of a value error, or "" for the other kinds.
pub(crate) fn what(error: &PhysicsError) -> &'static str {
    match error {
        PhysicsError::NotFinite { what, .. } | PhysicsError::OutOfRange { what, .. } => what,
        _ => "",
    }
}

pub(super) struct Resolver<'a> {
    source: &'a str,
    names: BTreeMap<String, ParticleId>,
    /// Particles in the file (all of them, so a constraint may name a later one).
    count: usize,
    /// The file's bodies, resolved before the constraints and springs that name them.
    pub(super) bodies: Vec<BodyInfo>,
}

impl Resolver<'_> {
    pub(super) fn error(&self, field: impl Into<String>, reason: impl Into<String>) -> SceneError {
        SceneError::at(self.source, field, reason)
    }

    fn particle(&mut self, i: usize, p: &ParticleTable) -> Result<SceneParticle, SceneError> {
        let path = format!("particle[{i}]");
        let id = ParticleId(i as u32);
        if let Some(name) = &p.name {
            if name.is_empty() {
                return Err(self.error(format!("{path}.name"), "a name must not be empty"));
            }
            if let Some(first) = self.names.insert(name.clone(), id) {
                return Err(self.error(
                    format!("{path}.name"),
                    format!(
                        "duplicate particle name \"{name}\" (already particle[{}])",
                        first.0
                    ),
                ));
            }
        }
        let mut desc = ParticleDesc::new(DVec3::from_array(p.position), p.mass);
        desc.velocity = p.velocity.map_or(DVec3::ZERO, DVec3::from_array);
        desc.radius = p.radius.unwrap_or(0.0);
        desc.drag = p.drag.unwrap_or(0.0);
        desc.validate().map_err(|e| {
            let field = match what(&e) {
                "particle position" => "position",
                "particle velocity" | "particle speed" => "velocity",
                "particle mass" => "mass",
                "particle radius" => "radius",
                "particle drag" => "drag",
                _ => "",
            };
            let path = if field.is_empty() {
                path.clone()
            } else {
                format!("{path}.{field}")
            };
            SceneError::physics(self.source, path, &e)
        })?;
        Ok(SceneParticle {
            name: p.name.clone(),
            desc,
        })
    }

    /// A particle reference at `field`. Names may refer to any particle of the
    /// file, since particles are resolved before constraints and springs.
    pub(super) fn id(&self, field: &str, r: &ParticleRef) -> Result<ParticleSlot, SceneError> {
        match r {
            ParticleRef::Index(i) if (*i as usize) < self.count => {
                Ok(ParticleSlot::File(ParticleId(*i)))
            }
            ParticleRef::Index(i) => Err(self.error(
                field,
                match self.count {
                    0 => format!("particle index {i} is out of range: the scene has no particles"),
                    n => format!(
                        "particle index {i} is out of range: the scene has {n} particles (0 to {})",
                        n - 1
                    ),
                },
            )),
            ParticleRef::Name(name) => self
                .names
                .get(name)
                .map(|&id| ParticleSlot::File(id))
                .ok_or_else(|| self.error(field, format!("unknown particle name \"{name}\""))),
            ParticleRef::Body(r) => self.body_particle(field, r),
        }
    }

    /// References that must be distinct, e.g. the ends of a rod.
    pub(super) fn distinct(
        &self,
        path: &str,
        fields: &[(&str, &ParticleRef)],
    ) -> Result<Vec<ParticleSlot>, SceneError> {
        let mut ids: Vec<ParticleSlot> = Vec::with_capacity(fields.len());
        for (key, r) in fields {
            let id = self.id(&format!("{path}.{key}"), r)?;
            if let Some(j) = ids.iter().position(|&other| other == id) {
                return Err(self.error(
                    format!("{path}.{key}"),
                    match id {
                        ParticleSlot::File(p) => {
                            format!("is the same particle ({}) as {}", p.0, fields[j].0)
                        }
                        body => format!("is the same particle ({body}) as {}", fields[j].0),
                    },
                ));
            }
            ids.push(id);
        }
        Ok(ids)
    }

    /// A list of distinct references at `path`.
    pub(super) fn list(
        &self,
        path: &str,
        refs: &[ParticleRef],
    ) -> Result<Vec<ParticleSlot>, SceneError> {
        let mut ids: Vec<ParticleSlot> = Vec::with_capacity(refs.len());
        for (k, r) in refs.iter().enumerate() {
            let field = format!("{path}[{k}]");
            let id = self.id(&field, r)?;
            if let Some(j) = ids.iter().position(|&other| other == id) {
                return Err(
                    self.error(field, format!("{id} is listed twice (also at {path}[{j}])"))
                );
            }
            ids.push(id);
        }
        Ok(ids)
    }

    fn spring(&self, i: usize, s: &SpringTable) -> Result<SceneSpring, SceneError> {
        let path = format!("spring[{i}]");
        let ids = self.distinct(&path, &[("a", &s.a), ("b", &s.b)])?;
        Ok(SceneSpring {
            a: ids[0],
            b: ids[1],
            stiffness: s.stiffness,
            damping: s.damping,
            length: s.length,
        })
    }
}
