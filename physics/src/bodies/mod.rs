//! Bodies: named groups of particles made by the builders (ropes, cloth, boxes,
//! ragdolls, balloons, ...). A rigid body has no orientation state of its own:
//! its rigidity emerges from distance constraints (the seed: "rigid body
//! dynamics as emerging behaviour"); its pose is *recovered* from its particles
//! after every step, as the best-fit rotation of its rest shape onto them.

pub mod hull;
pub mod overlap;
pub mod pose;

use glam::{DQuat, DVec3};

pub use overlap::box_overlap;
pub use pose::Pose;

/// A stable handle to a body.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct BodyId(pub u32);

/// What a body is, for tools and snapshots.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BodyKind {
    Rope,
    Chain,
    Cloth,
    Box,
    Tetrahedron,
    Convex,
    Ragdoll,
    Balloon,
    Soft,
    Pile,
    Sphere,
}

/// A face of a rigid body's hull: 3 or 4 vertex indices into the body's
/// particle list, wound counter-clockwise seen from outside.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Face {
    pub vertices: [u32; 4],
    pub count: u8,
}

impl Face {
    pub fn triangle(a: u32, b: u32, c: u32) -> Self {
        Self {
            vertices: [a, b, c, c],
            count: 3,
        }
    }

    pub fn quad(a: u32, b: u32, c: u32, d: u32) -> Self {
        Self {
            vertices: [a, b, c, d],
            count: 4,
        }
    }

    pub fn vertices(&self) -> &[u32] {
        &self.vertices[..self.count as usize]
    }
}

/// The rigid part of a body: its rest shape and the pose recovered last step.
#[derive(Clone, Debug, PartialEq)]
pub struct RigidShape {
    /// Rest positions relative to the rest centre of mass, in body order.
    pub rest: Vec<DVec3>,
    /// Hull faces (for hull contacts), indices into the body's particles.
    pub faces: Vec<Face>,
    /// Largest distance of a particle from the centre of mass.
    pub bound_radius: f64,
    pub pose: Pose,
}

/// One body.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    pub kind: BodyKind,
    /// The body's particles (world indices).
    pub particles: Vec<u32>,
    pub rigid: Option<RigidShape>,
    pub name: Option<String>,
    /// Capsule limbs between pairs of the body's particles (radius varying
    /// linearly between the two particles' radii): the narrow phase holds
    /// limbs of different collision groups apart along their whole length,
    /// not only at the particles.
    pub limbs: Vec<[u32; 2]>,
}

/// All bodies of a world.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BodySet {
    pub(crate) bodies: Vec<Body>,
    /// Indices of the rigid bodies, for the pose stage and hull contacts.
    pub(crate) rigid: Vec<u32>,
}

impl BodySet {
    pub fn len(&self) -> usize {
        self.bodies.len()
    }

    pub fn is_empty(&self) -> bool {
        self.bodies.is_empty()
    }

    pub fn get(&self, id: BodyId) -> Option<&Body> {
        self.bodies.get(id.0 as usize)
    }

    pub fn iter(&self) -> impl Iterator<Item = (BodyId, &Body)> {
        self.bodies
            .iter()
            .enumerate()
            .map(|(i, b)| (BodyId(i as u32), b))
    }

    /// Ids of the rigid bodies.
    pub fn rigid_ids(&self) -> impl Iterator<Item = BodyId> + '_ {
        self.rigid.iter().map(|&i| BodyId(i))
    }

    pub(crate) fn push(&mut self, body: Body) -> BodyId {
        let id = self.bodies.len() as u32;
        if body.rigid.is_some() {
            self.rigid.push(id);
        }
        self.bodies.push(body);
        BodyId(id)
    }
}

/// A rest shape centred on its mass-weighted centre: returns (centre, offsets).
pub fn centre_rest_shape(points: &[DVec3], masses: &[f64]) -> (DVec3, Vec<DVec3>) {
    let total: f64 = masses.iter().sum();
    let centre = if total > 0.0 {
        points
            .iter()
            .zip(masses)
            .fold(DVec3::ZERO, |acc, (p, m)| acc + (*p - points[0]) * *m)
            / total
            + points[0]
    } else {
        points
            .iter()
            .fold(DVec3::ZERO, |acc, p| acc + (*p - points[0]))
            / points.len() as f64
            + points[0]
    };
    (centre, points.iter().map(|p| *p - centre).collect())
}

/// The identity pose at `position`.
pub fn pose_at(position: DVec3) -> Pose {
    Pose {
        position,
        orientation: DQuat::IDENTITY,
    }
}
