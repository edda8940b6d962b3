//! A ragdoll from particles: a rigid torso (six particles, a rod between every
//! pair, one of them forward of the others so the torso has volume), a head
//! held rigidly on it, and capsule limbs (two particles with a radius and a rod)
//! that share their particles at the shoulders, elbows, hips and knees. Elbows,
//! knees and hips have angle limits (the seed's "elbows cannot bend backward",
//! here as the interior angle at the joint). Every particle has a radius, so the
//! ragdoll collides with the ground and static colliders; the whole ragdoll is
//! one body, hence one collision group: its own parts never fight. The limbs
//! are the body's capsule limbs, so another ragdoll's limbs meet them along
//! their length (crossed shins), not only at the joints' spheres.

use glam::{DQuat, DVec3};

use super::{Built, check_mass, name_body};
use crate::bodies::BodyKind;
use crate::error::{PhysicsError, finite_vec, in_range};
use crate::material::Material;
use crate::particles::{ParticleDesc, ParticleId};
use crate::world::World;

/// A ragdoll standing upright (facing +z) with its hips at `position`, then rotated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RagdollDesc {
    pub position: DVec3,
    pub rotation: DQuat,
    /// Standing height, feet to the top of the head (m).
    pub height: f64,
    /// Total mass (kg).
    pub mass: f64,
    pub material: Material,
    /// Smallest interior angle of an elbow or knee (radians; straight is π).
    pub min_joint_angle: f64,
}

impl RagdollDesc {
    pub fn new(position: DVec3, mass: f64) -> Self {
        Self {
            position,
            rotation: DQuat::IDENTITY,
            height: 1.8,
            mass,
            material: Material::default(),
            min_joint_angle: 30f64.to_radians(),
        }
    }
}

/// An angle-limited joint: the interior angle at `b` between `b→a` and `b→c`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joint {
    pub name: &'static str,
    pub a: ParticleId,
    pub b: ParticleId,
    pub c: ParticleId,
    pub min: f64,
    pub max: f64,
}

/// A built ragdoll: its body and particles, and its limited joints.
#[derive(Clone, Debug, PartialEq)]
pub struct Ragdoll {
    pub built: Built,
    pub joints: Vec<Joint>,
}

/// The particles of a 1.8 m ragdoll: name, offset from the hips, collision
/// radius, mass weight. The first six are the torso.
const POINTS: [(&str, [f64; 3], f64, f64); 15] = [
    ("left hip", [-0.10, 0.0, 0.0], 0.08, 6.0),
    ("right hip", [0.10, 0.0, 0.0], 0.08, 6.0),
    ("left shoulder", [-0.18, 0.50, 0.0], 0.07, 6.0),
    ("right shoulder", [0.18, 0.50, 0.0], 0.07, 6.0),
    ("neck", [0.0, 0.56, 0.0], 0.06, 6.0),
    ("belly", [0.0, 0.25, 0.10], 0.09, 6.0),
    ("head", [0.0, 0.73, 0.02], 0.11, 6.0),
    ("left elbow", [-0.32, 0.24, 0.02], 0.05, 2.0),
    ("left hand", [-0.42, -0.02, 0.08], 0.05, 1.0),
    ("right elbow", [0.32, 0.24, 0.02], 0.05, 2.0),
    ("right hand", [0.42, -0.02, 0.08], 0.05, 1.0),
    ("left knee", [-0.11, -0.45, 0.04], 0.06, 4.0),
    ("left foot", [-0.11, -0.87, 0.0], 0.06, 3.0),
    ("right knee", [0.11, -0.45, 0.04], 0.06, 4.0),
    ("right foot", [0.11, -0.87, 0.0], 0.06, 3.0),
];

const TORSO: usize = 6;
const HEAD: usize = 6;
/// Limb rods: (from, to) indices into [`POINTS`].
const LIMBS: [(usize, usize); 8] = [
    (2, 7),
    (7, 8),
    (3, 9),
    (9, 10),
    (0, 11),
    (11, 12),
    (1, 13),
    (13, 14),
];

/// Builds a ragdoll as one `Ragdoll` body.
pub fn ragdoll(
    world: &mut World,
    desc: &RagdollDesc,
    name: Option<String>,
) -> Result<Ragdoll, PhysicsError> {
    finite_vec("ragdoll position", desc.position)?;
    check_mass(desc.mass)?;
    in_range("ragdoll height", desc.height, 0.05, 100.0, "0.05 to 100 m")?;
    in_range(
        "ragdoll joint angle",
        desc.min_joint_angle,
        0.0,
        std::f64::consts::PI,
        "0 to 180 degrees",
    )?;
    let scale = desc.height / 1.8;
    let total_weight: f64 = POINTS.iter().map(|p| p.3).sum();
    let mut ids = Vec::with_capacity(POINTS.len());
    for (_, offset, radius, weight) in POINTS {
        let at = desc.position + desc.rotation * (DVec3::from_array(offset) * scale);
        let particle =
            ParticleDesc::new(at, desc.mass * weight / total_weight).with_radius(radius * scale);
        let id = world.add_particle(particle)?;
        world.set_material(id, desc.material)?;
        ids.push(id);
    }
    for i in 0..TORSO {
        for j in i + 1..TORSO {
            world.add_distance(ids[i], ids[j], None)?;
        }
    }
    for anchor in [2, 3, 4, 5] {
        world.add_distance(ids[HEAD], ids[anchor], None)?;
    }
    for (a, b) in LIMBS {
        world.add_distance(ids[a], ids[b], None)?;
    }
    let pi = std::f64::consts::PI;
    let bend = desc.min_joint_angle;
    // (name, a, b, c, min): elbows and knees bend to `bend`; hips stop a thigh
    // folding into the belly.
    let limits = [
        ("left elbow", 2, 7, 8, bend),
        ("right elbow", 3, 9, 10, bend),
        ("left knee", 0, 11, 12, bend),
        ("right knee", 1, 13, 14, bend),
        ("left hip", 2, 0, 11, 60f64.to_radians()),
        ("right hip", 3, 1, 13, 60f64.to_radians()),
    ];
    let mut joints = Vec::with_capacity(limits.len());
    for (joint, a, b, c, min) in limits {
        world.add_angle(ids[a], ids[b], ids[c], min, pi)?;
        joints.push(Joint {
            name: joint,
            a: ids[a],
            b: ids[b],
            c: ids[c],
            min,
            max: pi,
        });
    }
    let body = world.add_body(BodyKind::Ragdoll, &ids, None)?;
    let limbs: Vec<[ParticleId; 2]> = LIMBS.iter().map(|&(a, b)| [ids[a], ids[b]]).collect();
    world.add_limbs(body, &limbs)?;
    name_body(world, body, name);
    Ok(Ragdoll {
        built: Built {
            body,
            particles: ids,
        },
        joints,
    })
}

/// The names of a ragdoll's particles, in the order of [`Ragdoll::built`].
pub fn ragdoll_particle_names() -> impl Iterator<Item = &'static str> {
    POINTS.iter().map(|p| p.0)
}
