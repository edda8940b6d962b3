//! Rigid bodies from particles: boxes and convex point sets made rigid by
//! distance constraints between every pair of their particles; their poses.

use glam::{DQuat, DVec3};

use super::World;
use crate::bodies::{
    Body, BodyId, BodyKind, BodySet, Face, Pose, RigidShape, centre_rest_shape, hull, pose,
};
use crate::error::{PhysicsError, in_range};
use crate::material::Material;
use crate::particles::{ParticleDesc, ParticleId};
use crate::step::deformation::Damped;

impl World {
    pub fn bodies(&self) -> &BodySet {
        &self.bodies
    }

    /// The pose recovered from a rigid body's particles at the end of the last
    /// step (or at creation).
    pub fn body_pose(&self, id: BodyId) -> Option<Pose> {
        self.bodies.get(id)?.rigid.as_ref().map(|r| r.pose)
    }

    /// Registers a body made of existing particles (a builder's output). Its
    /// particles get one collision group, so they do not collide with each other.
    pub fn add_body(
        &mut self,
        kind: BodyKind,
        particles: &[ParticleId],
        name: Option<String>,
    ) -> Result<BodyId, PhysicsError> {
        for &p in particles {
            self.particles.check(p)?;
        }
        let group = self.bodies.len() as u32 + 1;
        for &p in particles {
            self.set_collision_group(p, group)?;
        }
        let id = self.bodies.push(Body {
            kind,
            particles: particles.iter().map(|p| p.0).collect(),
            rigid: None,
            name,
            limbs: Vec::new(),
        });
        self.invalidate();
        Ok(id)
    }

    /// Makes each pair of `limbs` a capsule limb of body `id` (see
    /// [`Body::limbs`](crate::bodies::Body::limbs)); both particles must be the body's.
    pub fn add_limbs(&mut self, id: BodyId, limbs: &[[ParticleId; 2]]) -> Result<(), PhysicsError> {
        let count = self.bodies.len();
        let unknown = PhysicsError::UnknownHandle {
            what: "body",
            index: id.0,
            count,
        };
        let Some(body) = self.bodies.bodies.get_mut(id.0 as usize) else {
            return Err(unknown);
        };
        if let Some(p) = limbs
            .iter()
            .flatten()
            .find(|p| !body.particles.contains(&p.0))
        {
            return Err(PhysicsError::InvalidConstraint {
                kind: "limb",
                reason: format!("particle {} is not in body {}", p.0, id.0),
            });
        }
        body.limbs.extend(limbs.iter().map(|[a, b]| [a.0, b.0]));
        self.invalidate();
        Ok(())
    }

    /// A rigid body from `points` (world positions) of total `mass`: one particle
    /// per point, a distance constraint between every pair, and `faces` (indices
    /// into `points`, outward) or, when `None`, the convex hull of the points.
    pub fn add_rigid(
        &mut self,
        kind: BodyKind,
        points: &[DVec3],
        faces: Option<Vec<Face>>,
        mass: f64,
        material: Material,
    ) -> Result<BodyId, PhysicsError> {
        in_range(
            "body mass",
            mass,
            1.0e-9,
            1.0e12,
            "greater than 0, at most 1e12 kg",
        )?;
        material.validate()?;
        let faces = match faces {
            Some(f) => f,
            None => hull::convex_hull(points).ok_or_else(|| PhysicsError::InvalidConstraint {
                kind: "rigid body",
                reason: format!(
                    "{} points have no convex hull with volume (need 4 to {}, not all on one plane)",
                    points.len(),
                    hull::MAX_HULL_POINTS
                ),
            })?,
        };
        let each = mass / points.len() as f64;
        let mut ids = Vec::with_capacity(points.len());
        for &p in points {
            let id = self.add_particle(ParticleDesc::new(p, each))?;
            self.set_material(id, material)?;
            ids.push(id);
        }
        for i in 0..ids.len() {
            for j in i + 1..ids.len() {
                self.add_distance(ids[i], ids[j], None)?;
            }
        }
        let masses = vec![each; points.len()];
        let (centre, rest) = centre_rest_shape(points, &masses);
        let bound_radius = rest.iter().map(|r| r.length()).fold(0.0, f64::max);
        let faces = orient_faces(points, centre, faces);
        let id = self.add_body(kind, &ids, None)?;
        if let Some(body) = self.bodies.bodies.get_mut(id.0 as usize) {
            body.rigid = Some(RigidShape {
                rest,
                faces,
                bound_radius,
                pose: Pose {
                    position: centre,
                    orientation: DQuat::IDENTITY,
                },
            });
        }
        self.bodies.rigid.push(id.0);
        self.invalidate();
        Ok(id)
    }

    /// A rigid box: 8 corner particles, 28 rods, 6 faces.
    pub fn add_box(
        &mut self,
        centre: DVec3,
        half_extents: DVec3,
        rotation: DQuat,
        mass: f64,
        material: Material,
    ) -> Result<BodyId, PhysicsError> {
        if !(half_extents.min_element() > 0.0) || !half_extents.is_finite() {
            return Err(PhysicsError::InvalidConstraint {
                kind: "box",
                reason: format!("half extents {half_extents} must be positive and finite"),
            });
        }
        let rotation = rotation.normalize();
        let points: Vec<DVec3> = (0..8)
            .map(|c| {
                let corner = DVec3::new(
                    if c & 1 == 0 { -1.0 } else { 1.0 },
                    if c & 2 == 0 { -1.0 } else { 1.0 },
                    if c & 4 == 0 { -1.0 } else { 1.0 },
                );
                centre + rotation * (corner * half_extents)
            })
            .collect();
        let faces = vec![
            Face::quad(0, 4, 6, 2),
            Face::quad(1, 5, 7, 3),
            Face::quad(0, 1, 5, 4),
            Face::quad(2, 3, 7, 6),
            Face::quad(0, 1, 3, 2),
            Face::quad(4, 5, 7, 6),
        ];
        let id = self.add_rigid(BodyKind::Box, &points, Some(faces), mass, material)?;
        if let Some(rigid) = self
            .bodies
            .bodies
            .get_mut(id.0 as usize)
            .and_then(|b| b.rigid.as_mut())
        {
            // The rest shape is axis-aligned; the box starts rotated.
            rigid.rest = rigid.rest.iter().map(|r| rotation.inverse() * *r).collect();
            rigid.pose.orientation = rotation;
        }
        Ok(id)
    }

    /// Damps body `id`'s deformation: after every substep's solve, each of
    /// its particles' velocity is moved by `factor` (0 to 1) towards the
    /// body's rigid motion, its translation and rotation untouched
    /// (`step/deformation.rs`). 0 removes the damping.
    pub fn set_deformation_damping(&mut self, id: BodyId, factor: f64) -> Result<(), PhysicsError> {
        let count = self.bodies.len();
        let body = self.bodies.get(id).ok_or(PhysicsError::UnknownHandle {
            what: "body",
            index: id.0,
            count,
        })?;
        let factor = in_range("deformation damping", factor, 0.0, 1.0, "0 to 1")?;
        let members = body.particles.clone();
        self.deformation.retain(|d| d.body != id.0);
        if factor > 0.0 {
            self.deformation.push(Damped::new(id.0, members, factor));
        }
        Ok(())
    }

    /// Places a rigid body at `pose`, at rest.
    pub fn set_body_pose(&mut self, id: BodyId, pose: Pose) -> Result<(), PhysicsError> {
        let count = self.bodies.len();
        let body =
            self.bodies
                .bodies
                .get_mut(id.0 as usize)
                .ok_or(PhysicsError::UnknownHandle {
                    what: "body",
                    index: id.0,
                    count,
                })?;
        let Some(rigid) = body.rigid.as_mut() else {
            return Err(PhysicsError::InvalidConstraint {
                kind: "body",
                reason: format!("body {} is not rigid: it has no pose", id.0),
            });
        };
        crate::error::finite_vec("pose position", pose.position)?;
        let orientation = pose.orientation.normalize();
        for (&p, r) in body.particles.iter().zip(&rigid.rest) {
            let at = pose.position + orientation * *r;
            self.particles.position[p as usize] = at;
            self.particles.previous[p as usize] = at;
        }
        rigid.pose = Pose {
            position: pose.position,
            orientation,
        };
        let moved = body.particles.clone();
        moved.iter().for_each(|&p| self.wake_moved(p as usize));
        Ok(())
    }

    /// The pose stage: recovers every awake rigid body's pose from its
    /// particles (a sleeping one keeps the pose it slept with).
    pub(crate) fn recover_poses(&mut self) {
        let positions = &self.particles.position;
        let inv_mass = &self.particles.inv_mass;
        let BodySet { bodies, rigid } = &mut self.bodies;
        let mut points = Vec::new();
        let mut masses = Vec::new();
        for &b in rigid.iter() {
            let body = &mut bodies[b as usize];
            let Some(shape) = body.rigid.as_mut() else {
                continue;
            };
            if body
                .particles
                .first()
                .is_some_and(|&p| self.sleep.is_asleep(p as usize))
            {
                continue;
            }
            points.clear();
            masses.clear();
            for &p in &body.particles {
                points.push(positions[p as usize]);
                let w = inv_mass[p as usize];
                masses.push(if w > 0.0 { 1.0 / w } else { 1.0e12 });
            }
            shape.pose = pose::recover(&points, &masses, &shape.rest, shape.pose.orientation);
        }
    }
}

/// Winds every face so that its normal points away from `centre`.
fn orient_faces(points: &[DVec3], centre: DVec3, faces: Vec<Face>) -> Vec<Face> {
    faces
        .into_iter()
        .map(|mut face| {
            let count = face.count as usize;
            let v = |k: usize| points[face.vertices[k] as usize];
            let mut normal = DVec3::ZERO;
            let mut mid = DVec3::ZERO;
            for k in 0..count {
                normal += (v(k) - centre).cross(v((k + 1) % count) - centre);
                mid += v(k);
            }
            mid /= count as f64;
            if normal.dot(mid - centre) < 0.0 {
                face.vertices[..count].reverse();
            }
            face
        })
        .collect()
}
