//! The TOML layout of a scene file, exactly as written: serde types with every
//! table closed to unknown keys. Nothing here is validated beyond types; see
//! `resolve.rs` for names, ranges and which fields each constraint kind takes.

use serde::Deserialize;

use quiver_physics::constraints::ConstraintKind;
use quiver_physics::{ConstraintOrder, DtCorrection, SolverKind};

/// The whole file.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SceneFile {
    #[serde(default)]
    pub world: WorldTable,
    #[serde(default)]
    pub particle: Vec<ParticleTable>,
    #[serde(default)]
    pub constraint: Vec<ConstraintTable>,
    #[serde(default)]
    pub spring: Vec<SpringTable>,
    #[serde(default)]
    pub body: Vec<super::format_bodies::BodyTable>,
    #[serde(default)]
    pub collider: Vec<super::format_bodies::ColliderTable>,
    pub collision: Option<super::format_bodies::CollisionTable>,
    pub sleep: Option<SleepTable>,
    pub avatar: Option<super::format_bodies::AvatarTable>,
    #[serde(default)]
    pub network: NetworkTable,
}

/// `[network]`: what a server running the scene sends its players.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct NetworkTable {
    /// Metres; 0: every player looks at the whole world.
    pub interest_radius: Option<f64>,
}

/// `[world]`: every key optional; defaults are those of `WorldSettings`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct WorldTable {
    pub name: Option<String>,
    pub description: Option<String>,
    pub gravity: Option<[f64; 3]>,
    pub dt: Option<f64>,
    pub iterations: Option<u32>,
    pub tolerance: Option<f64>,
    pub substeps: Option<u32>,
    pub damping: Option<f64>,
    pub solver: Option<SolverKind>,
    pub order: Option<ConstraintOrder>,
    pub relaxation: Option<f64>,
    pub dt_correction: Option<DtCorrection>,
}

/// `[sleep]`: every key optional; defaults are those of `SleepSettings`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SleepTable {
    pub enabled: Option<bool>,
    pub velocity: Option<f64>,
    pub displacement: Option<f64>,
    pub time: Option<f64>,
}

/// `[[particle]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ParticleTable {
    pub name: Option<String>,
    pub position: [f64; 3],
    pub mass: f64,
    pub velocity: Option<[f64; 3]>,
    pub radius: Option<f64>,
    pub drag: Option<f64>,
}

/// A particle named by its index in the file (from 0), by its `name`, or as
/// one of a body's particles: `{ body = "crate", particle = 3 }`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(
    untagged,
    expecting = "a particle index (an integer from 0), a particle name (a string) \
                 or a body's particle ({ body = NAME or INDEX, particle = INDEX or CORNER })"
)]
pub(crate) enum ParticleRef {
    Index(u32),
    Name(String),
    Body(BodyParticleRef),
}

/// `{ body = ..., particle = ... }`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct BodyParticleRef {
    pub body: BodyRef,
    pub particle: LocalRef,
}

/// A `[[body]]` by its index among the file's bodies (from 0) or its `name`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(untagged)]
pub(crate) enum BodyRef {
    Index(u32),
    Name(String),
}

/// One of a body's particles: its index among them (from 0), or for a box a
/// corner's name (`"+x-y+z"`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(untagged)]
pub(crate) enum LocalRef {
    Index(u32),
    Corner(String),
}

/// `[[constraint]]`: one flat table for every kind, so that a key that exists
/// but does not belong to the table's `kind` can be reported by name
/// (`resolve.rs` checks which keys each kind accepts).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ConstraintTable {
    pub kind: ConstraintKind,
    pub a: Option<ParticleRef>,
    pub b: Option<ParticleRef>,
    pub c: Option<ParticleRef>,
    pub length: Option<f64>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub particle: Option<ParticleRef>,
    pub position: Option<[f64; 3]>,
    pub point: Option<[f64; 3]>,
    pub normal: Option<[f64; 3]>,
    pub particles: Option<Vec<ParticleRef>>,
    pub triangles: Option<Vec<[ParticleRef; 3]>>,
    pub tetrahedra: Option<Vec<[ParticleRef; 4]>>,
    pub volume: Option<f64>,
}

impl ConstraintTable {
    /// The optional keys present in this table, in declaration order.
    pub fn present_keys(&self) -> Vec<&'static str> {
        let keys = [
            ("a", self.a.is_some()),
            ("b", self.b.is_some()),
            ("c", self.c.is_some()),
            ("length", self.length.is_some()),
            ("min", self.min.is_some()),
            ("max", self.max.is_some()),
            ("particle", self.particle.is_some()),
            ("position", self.position.is_some()),
            ("point", self.point.is_some()),
            ("normal", self.normal.is_some()),
            ("particles", self.particles.is_some()),
            ("triangles", self.triangles.is_some()),
            ("tetrahedra", self.tetrahedra.is_some()),
            ("volume", self.volume.is_some()),
        ];
        keys.iter()
            .filter(|(_, present)| *present)
            .map(|(key, _)| *key)
            .collect()
    }
}

/// `[[spring]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SpringTable {
    pub a: ParticleRef,
    pub b: ParticleRef,
    pub stiffness: f64,
    #[serde(default)]
    pub damping: f64,
    pub length: Option<f64>,
}
