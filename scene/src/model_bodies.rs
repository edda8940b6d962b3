//! The checked forms of `[[body]]`, `[[collider]]` and `[avatar]`: builder
//! descriptions ready to build, static shapes, and the avatar template.

use glam::{DQuat, DVec3};

use quiver_physics::builders::{
    BalloonDesc, ClothDesc, CubesDesc, PileDesc, PyramidDesc, RagdollDesc, RopeDesc, SoftBoxDesc,
    SoftDesc,
};
use quiver_physics::{Material, Shape};

/// What a `[[body]]` builds: the builder and its description.
#[derive(Clone, Debug, PartialEq)]
pub enum BodySpec {
    /// A rope of rods or a chain of links ([`quiver_physics::builders::rope_body`]).
    Rope(RopeDesc),
    Cloth(ClothDesc),
    Box {
        centre: DVec3,
        half_extents: DVec3,
        rotation: DQuat,
        mass: f64,
    },
    Tetrahedron {
        centre: DVec3,
        size: f64,
        rotation: DQuat,
        mass: f64,
    },
    Convex {
        centre: DVec3,
        points: Vec<DVec3>,
        rotation: DQuat,
        mass: f64,
    },
    Sphere {
        centre: DVec3,
        radius: f64,
        mass: f64,
    },
    Ragdoll(RagdollDesc),
    Balloon(BalloonDesc),
    SoftBox(SoftBoxDesc),
    SoftBalloon(BalloonDesc, SoftDesc),
    Pile(PileDesc),
    Pyramid(PyramidDesc),
    Cubes(CubesDesc),
}

/// A `[[body]]`: built after the scene's own particles, so particle ids of
/// `[[particle]]` tables stay their file index.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneBody {
    pub name: Option<String>,
    /// The material of every particle the body makes.
    pub material: Material,
    /// The starting velocity of every movable particle the body makes.
    pub velocity: Option<DVec3>,
    /// The starting spin (rad/s) about the mass-weighted centre of the body's
    /// movable particles: each moves at `velocity + ω × (p - centre)`.
    pub angular_velocity: Option<DVec3>,
    pub spec: BodySpec,
}

/// A `[[collider]]`: static geometry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneCollider {
    pub shape: Shape,
    pub material: Material,
}

/// The shape of a player's avatar.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AvatarShape {
    Sphere {
        radius: f64,
    },
    /// Upright; `height` is the total height, caps included (`> 2 radius`).
    Capsule {
        radius: f64,
        height: f64,
    },
}

/// `[avatar]`: the template of the avatar each player gets (used by the
/// server; the engine does not read it).
#[derive(Clone, Debug, PartialEq)]
pub struct AvatarTemplate {
    pub shape: AvatarShape,
    /// Total mass (kg).
    pub mass: f64,
    pub material: Material,
    /// Spawn points, used in turn; never empty.
    pub spawn: Vec<DVec3>,
    /// Most players the scene admits.
    pub max_players: u32,
}

/// What a constraint naming a body's particle needs to know of the body
/// before it is built: its name, and whether it is a box (corners by name).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct BodyInfo {
    pub name: Option<String>,
    pub is_box: bool,
}

impl BodyInfo {
    pub fn of(body: &SceneBody) -> BodyInfo {
        BodyInfo {
            name: body.name.clone(),
            is_box: matches!(body.spec, BodySpec::Box { .. }),
        }
    }
}
