//! The TOML layout of `[[body]]`, `[[collider]]`, `[collision]` and `[avatar]`,
//! exactly as written (serde types, every table closed to unknown keys). As for
//! `[[constraint]]`, one flat table serves every kind so that a key of another
//! kind is reported by name (`body.rs` and `collider.rs` check which keys each
//! kind takes, and the values).

use serde::Deserialize;

/// `kind` of a `[[body]]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum BodyKindName {
    Rope,
    Chain,
    Cloth,
    Box,
    Tetrahedron,
    Convex,
    Sphere,
    Ragdoll,
    Balloon,
    SoftBox,
    SoftBalloon,
    Pile,
    Pyramid,
    Cubes,
}

impl BodyKindName {
    pub fn name(self) -> &'static str {
        match self {
            Self::Rope => "rope",
            Self::Chain => "chain",
            Self::Cloth => "cloth",
            Self::Box => "box",
            Self::Tetrahedron => "tetrahedron",
            Self::Convex => "convex",
            Self::Sphere => "sphere",
            Self::Ragdoll => "ragdoll",
            Self::Balloon => "balloon",
            Self::SoftBox => "soft_box",
            Self::SoftBalloon => "soft_balloon",
            Self::Pile => "pile",
            Self::Pyramid => "pyramid",
            Self::Cubes => "cubes",
        }
    }
}

/// `pin` of a cloth.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum ClothPinName {
    None,
    Corners,
    Edge,
}

/// `material = { static_friction, kinetic_friction, restitution }`; absent
/// keys take the default material's values.
#[derive(Clone, Copy, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct MaterialTable {
    pub static_friction: Option<f64>,
    pub kinetic_friction: Option<f64>,
    pub restitution: Option<f64>,
}

/// Lists the optional keys of a flat table that are present, in declaration order.
macro_rules! present_keys {
    ($table:expr, $($key:ident),* $(,)?) => {
        [$((stringify!($key), $table.$key.is_some())),*]
            .iter()
            .filter(|(_, present)| *present)
            .map(|(key, _)| *key)
            .collect::<Vec<&'static str>>()
    };
}

/// `[[body]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct BodyTable {
    pub kind: BodyKindName,
    pub name: Option<String>,
    pub mass: Option<f64>,
    pub material: Option<MaterialTable>,
    pub velocity: Option<[f64; 3]>,
    pub angular_velocity: Option<[f64; 3]>,
    pub position: Option<[f64; 3]>,
    pub rotation: Option<[f64; 4]>,
    pub rotation_degrees: Option<[f64; 3]>,
    pub start: Option<[f64; 3]>,
    pub end: Option<[f64; 3]>,
    pub segments: Option<usize>,
    pub slack: Option<f64>,
    pub pin_start: Option<bool>,
    pub pin_end: Option<bool>,
    pub particle_radius: Option<f64>,
    pub origin: Option<[f64; 3]>,
    pub columns: Option<usize>,
    pub rows: Option<usize>,
    pub spacing: Option<f64>,
    pub along: Option<[f64; 3]>,
    pub across: Option<[f64; 3]>,
    pub pin: Option<ClothPinName>,
    pub shear: Option<bool>,
    pub bend: Option<bool>,
    pub half_extents: Option<[f64; 3]>,
    pub size: Option<f64>,
    pub points: Option<Vec<[f64; 3]>>,
    pub radius: Option<f64>,
    pub height: Option<f64>,
    pub min_joint_angle: Option<f64>,
    pub subdivisions: Option<u32>,
    pub pressure: Option<f64>,
    pub deformation_damping: Option<f64>,
    pub stiffness: Option<f64>,
    pub damping: Option<f64>,
    pub count: Option<usize>,
    pub half_width: Option<f64>,
    pub wall_height: Option<f64>,
    pub seed: Option<u64>,
    pub levels: Option<usize>,
    pub gap: Option<f64>,
    pub max_tilt: Option<f64>,
}

impl BodyTable {
    /// The optional keys present (besides `kind` and the keys every body takes).
    pub fn present_keys(&self) -> Vec<&'static str> {
        present_keys!(
            self,
            mass,
            position,
            rotation,
            rotation_degrees,
            start,
            end,
            segments,
            slack,
            pin_start,
            pin_end,
            particle_radius,
            origin,
            columns,
            rows,
            spacing,
            along,
            across,
            pin,
            shear,
            bend,
            half_extents,
            size,
            points,
            radius,
            height,
            min_joint_angle,
            subdivisions,
            pressure,
            deformation_damping,
            stiffness,
            damping,
            count,
            half_width,
            wall_height,
            seed,
            levels,
            gap,
            max_tilt,
        )
    }
}

/// `kind` of a `[[collider]]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum ColliderKindName {
    Plane,
    Box,
    Capsule,
    Sphere,
}

/// `[[collider]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ColliderTable {
    pub kind: ColliderKindName,
    pub material: Option<MaterialTable>,
    pub point: Option<[f64; 3]>,
    pub normal: Option<[f64; 3]>,
    pub center: Option<[f64; 3]>,
    pub half_extents: Option<[f64; 3]>,
    pub rotation: Option<[f64; 4]>,
    pub rotation_degrees: Option<[f64; 3]>,
    pub a: Option<[f64; 3]>,
    pub b: Option<[f64; 3]>,
    pub radius: Option<f64>,
}

impl ColliderTable {
    pub fn present_keys(&self) -> Vec<&'static str> {
        present_keys!(
            self,
            point,
            normal,
            center,
            half_extents,
            rotation,
            rotation_degrees,
            a,
            b,
            radius,
        )
    }
}

/// `[collision]`: every key optional; defaults are those of `CollisionSettings`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct CollisionTable {
    pub margin: Option<f64>,
    pub collide_connected: Option<bool>,
    pub restitution_threshold: Option<f64>,
    pub stack_mass_scaling: Option<f64>,
}

/// `shape` of the `[avatar]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum AvatarShapeName {
    Sphere,
    Capsule,
}

/// `[avatar]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct AvatarTable {
    pub shape: AvatarShapeName,
    pub radius: f64,
    pub height: Option<f64>,
    pub mass: f64,
    pub material: Option<MaterialTable>,
    pub spawn: Vec<[f64; 3]>,
    pub max_players: Option<u32>,
}
