//! Adding constraints and springs: every handle and value is checked here, so
//! nothing past this point can see an unknown particle or a non-finite number.

use glam::DVec3;

use super::World;
use crate::constraints::plane::PlaneTargets;
use crate::constraints::volume;
use crate::constraints::{
    AngleConstraint, AngleSet, ConstraintId, ConstraintKind, HalfSpace, PairConstraint, PairSet,
    Pin, PinId, PinSet, PlaneId, PlaneSet, PointSetSet, VolumeSet,
};
use crate::error::{PhysicsError, finite, finite_vec, in_range};
use crate::particles::{MAX_COORDINATE, ParticleId};
use crate::springs::{Spring, SpringDesc, SpringId, SpringSet};

fn invalid(kind: ConstraintKind, reason: impl Into<String>) -> PhysicsError {
    PhysicsError::InvalidConstraint {
        kind: kind.name(),
        reason: reason.into(),
    }
}

fn check_length(kind: ConstraintKind, length: f64) -> Result<f64, PhysicsError> {
    finite("constraint length", length)?;
    if !(0.0..=MAX_COORDINATE).contains(&length) {
        return Err(invalid(
            kind,
            format!("length {length} must be between 0 and 1e9 m"),
        ));
    }
    Ok(length)
}

impl World {
    fn distinct(&self, kind: ConstraintKind, ids: &[ParticleId]) -> Result<Vec<u32>, PhysicsError> {
        let mut out = Vec::with_capacity(ids.len());
        for &id in ids {
            self.particles.check(id)?;
            if out.contains(&id.0) {
                return Err(invalid(kind, format!("particle {} appears twice", id.0)));
            }
            out.push(id.0);
        }
        Ok(out)
    }

    fn pair(
        &self,
        kind: ConstraintKind,
        a: ParticleId,
        b: ParticleId,
        length: Option<f64>,
    ) -> Result<PairConstraint, PhysicsError> {
        let ids = self.distinct(kind, &[a, b])?;
        let length = match length {
            Some(l) => check_length(kind, l)?,
            None => {
                (self.particles.position[a.index()] - self.particles.position[b.index()]).length()
            }
        };
        Ok(PairConstraint {
            a: ids[0],
            b: ids[1],
            length,
        })
    }

    /// `|a - b| = length` (a rod); `None` keeps the current distance.
    pub fn add_distance(
        &mut self,
        a: ParticleId,
        b: ParticleId,
        length: Option<f64>,
    ) -> Result<ConstraintId, PhysicsError> {
        let c = self.pair(ConstraintKind::Distance, a, b, length)?;
        let index = self
            .constraints
            .distance
            .get_or_insert_with(PairSet::new)
            .push(c);
        self.invalidate();
        Ok(ConstraintId {
            kind: ConstraintKind::Distance,
            index,
        })
    }

    /// `|a - b| >= length` (two spheres); `None` keeps the current distance.
    pub fn add_min_distance(
        &mut self,
        a: ParticleId,
        b: ParticleId,
        length: Option<f64>,
    ) -> Result<ConstraintId, PhysicsError> {
        let c = self.pair(ConstraintKind::MinDistance, a, b, length)?;
        let index = self
            .constraints
            .min_distance
            .get_or_insert_with(PairSet::new)
            .push(c);
        self.invalidate();
        Ok(ConstraintId {
            kind: ConstraintKind::MinDistance,
            index,
        })
    }

    /// `|a - b| <= length` (a rope); `None` keeps the current distance.
    pub fn add_max_distance(
        &mut self,
        a: ParticleId,
        b: ParticleId,
        length: Option<f64>,
    ) -> Result<ConstraintId, PhysicsError> {
        let c = self.pair(ConstraintKind::MaxDistance, a, b, length)?;
        let index = self
            .constraints
            .max_distance
            .get_or_insert_with(PairSet::new)
            .push(c);
        self.invalidate();
        Ok(ConstraintId {
            kind: ConstraintKind::MaxDistance,
            index,
        })
    }

    /// Pins `particle` to `target` (its current position when `None`).
    pub fn add_pin(
        &mut self,
        particle: ParticleId,
        target: Option<DVec3>,
    ) -> Result<PinId, PhysicsError> {
        let index = self.particles.check(particle)?;
        let target = match target {
            Some(t) => finite_vec("pin target", t)?,
            None => self.particles.position[index],
        };
        let pins = self.constraints.pin.get_or_insert_with(PinSet::default);
        pins.pins.push(Pin {
            particle: particle.0,
            target,
        });
        let id = PinId((pins.pins.len() - 1) as u32);
        self.invalidate();
        Ok(id)
    }

    /// Moves a pin's target (a kinematic handle); the particle follows next solve.
    pub fn set_pin_target(&mut self, pin: PinId, target: DVec3) -> Result<(), PhysicsError> {
        finite_vec("pin target", target)?;
        let pins = self.constraints.pin.as_mut().map(|p| &mut p.pins);
        let count = pins.as_ref().map_or(0, |p| p.len());
        match pins.and_then(|p| p.get_mut(pin.0 as usize)) {
            Some(p) => {
                p.target = target;
                Ok(())
            }
            None => Err(PhysicsError::UnknownHandle {
                what: "pin",
                index: pin.0,
                count,
            }),
        }
    }

    /// Keeps particles on the side of the plane through `point` that `normal`
    /// points to, at least their radius away: every particle (also ones added
    /// later) when `particles` is `None`, else those listed.
    pub fn add_plane(
        &mut self,
        point: DVec3,
        normal: DVec3,
        particles: Option<&[ParticleId]>,
    ) -> Result<PlaneId, PhysicsError> {
        finite_vec("plane point", point)?;
        finite_vec("plane normal", normal)?;
        let length = normal.length();
        if !(length > 1.0e-9) {
            return Err(invalid(ConstraintKind::Plane, "normal has zero length"));
        }
        let targets = match particles {
            None => PlaneTargets::All,
            Some(ids) => PlaneTargets::Particles(self.distinct(ConstraintKind::Plane, ids)?),
        };
        let set = self.constraints.plane.get_or_insert_with(PlaneSet::default);
        set.planes.push((
            HalfSpace {
                point,
                normal: normal / length,
            },
            targets,
        ));
        let id = PlaneId((set.planes.len() - 1) as u32);
        self.invalidate();
        Ok(id)
    }

    /// The ground `y >= 0` (plus each particle's radius) for every particle.
    pub fn add_ground(&mut self) -> Result<PlaneId, PhysicsError> {
        self.add_plane(DVec3::ZERO, DVec3::Y, None)
    }

    /// The angle at `b` between `b→a` and `b→c` stays within `[min, max]` radians.
    pub fn add_angle(
        &mut self,
        a: ParticleId,
        b: ParticleId,
        c: ParticleId,
        min: f64,
        max: f64,
    ) -> Result<ConstraintId, PhysicsError> {
        let kind = ConstraintKind::Angle;
        let ids = self.distinct(kind, &[a, b, c])?;
        in_range(
            "angle min",
            min,
            0.0,
            std::f64::consts::PI,
            "0 to 180 degrees",
        )?;
        in_range(
            "angle max",
            max,
            0.0,
            std::f64::consts::PI,
            "0 to 180 degrees",
        )?;
        if min > max {
            return Err(invalid(kind, "min is greater than max"));
        }
        let set = self.constraints.angle.get_or_insert_with(AngleSet::default);
        set.items.push(AngleConstraint {
            a: ids[0],
            b: ids[1],
            c: ids[2],
            min,
            max,
        });
        let index = (set.items.len() - 1) as u32;
        self.invalidate();
        Ok(ConstraintId { kind, index })
    }

    /// All `particles` (at least 4) stay on one plane.
    pub fn add_coplanar(&mut self, particles: &[ParticleId]) -> Result<ConstraintId, PhysicsError> {
        let kind = ConstraintKind::Coplanar;
        let ids = self.distinct(kind, particles)?;
        if ids.len() < 4 {
            return Err(invalid(
                kind,
                "needs at least 4 particles (3 are always coplanar)",
            ));
        }
        let index = self
            .constraints
            .coplanar
            .get_or_insert_with(PointSetSet::new)
            .push(&ids);
        self.invalidate();
        Ok(ConstraintId { kind, index })
    }

    /// All `particles` (at least 3) stay on one line.
    pub fn add_collinear(
        &mut self,
        particles: &[ParticleId],
    ) -> Result<ConstraintId, PhysicsError> {
        let kind = ConstraintKind::Collinear;
        let ids = self.distinct(kind, particles)?;
        if ids.len() < 3 {
            return Err(invalid(
                kind,
                "needs at least 3 particles (2 are always collinear)",
            ));
        }
        let index = self
            .constraints
            .collinear
            .get_or_insert_with(PointSetSet::new)
            .push(&ids);
        self.invalidate();
        Ok(ConstraintId { kind, index })
    }

    /// `particles` keep the volume enclosed by `triangles` (a closed mesh wound
    /// outwards, counter-clockwise seen from outside) plus `tetrahedra`. With
    /// neither, the particles must be exactly 4 and form one tetrahedron.
    /// `rest_volume` defaults to the current volume.
    pub fn add_volume(
        &mut self,
        particles: &[ParticleId],
        triangles: &[[ParticleId; 3]],
        tetrahedra: &[[ParticleId; 4]],
        rest_volume: Option<f64>,
    ) -> Result<ConstraintId, PhysicsError> {
        let kind = ConstraintKind::Volume;
        let members = self.distinct(kind, particles)?;
        if members.len() < 4 {
            return Err(invalid(kind, "needs at least 4 particles"));
        }
        let member = |id: &ParticleId| -> Result<u32, PhysicsError> {
            if members.contains(&id.0) {
                Ok(id.0)
            } else {
                Err(invalid(
                    kind,
                    format!(
                        "particle {} is used by a triangle or tetrahedron but is not in `particles`",
                        id.0
                    ),
                ))
            }
        };
        let mut tris = Vec::with_capacity(triangles.len());
        for t in triangles {
            tris.push([member(&t[0])?, member(&t[1])?, member(&t[2])?]);
        }
        let mut tets = Vec::with_capacity(tetrahedra.len());
        for t in tetrahedra {
            tets.push([
                member(&t[0])?,
                member(&t[1])?,
                member(&t[2])?,
                member(&t[3])?,
            ]);
        }
        if tris.is_empty() && tets.is_empty() {
            if members.len() != 4 {
                return Err(invalid(
                    kind,
                    "give `triangles` (a closed mesh) or `tetrahedra`; without them the particles must be exactly 4",
                ));
            }
            // One tetrahedron, wound so that its volume is not negative.
            let [a, b, c, d] = [0, 1, 2, 3].map(|k| members[k]);
            let wound = volume::mesh_volume(&self.particles.position, a, &[], &[[a, b, c, d]]);
            tets.push(if wound < 0.0 {
                [a, c, b, d]
            } else {
                [a, b, c, d]
            });
        }
        let current = volume::mesh_volume(&self.particles.position, members[0], &tris, &tets);
        let rest = match rest_volume {
            Some(v) => finite("rest volume", v)?,
            None => current,
        };
        if !(rest > 0.0) {
            return Err(invalid(
                kind,
                format!(
                    "rest volume {rest} m³ must be positive (current volume {current} m³: is the mesh closed and wound outwards?)"
                ),
            ));
        }
        let set = self
            .constraints
            .volume
            .get_or_insert_with(VolumeSet::default);
        let index = set.push(&members, &tris, &tets, rest);
        self.invalidate();
        Ok(ConstraintId { kind, index })
    }

    /// A soft spring between `a` and `b`; see [`crate::springs`] for its stability clamp.
    pub fn add_spring(&mut self, desc: SpringDesc) -> Result<SpringId, PhysicsError> {
        let ids = self.distinct(ConstraintKind::Distance, &[desc.a, desc.b])?;
        in_range(
            "spring stiffness",
            desc.stiffness,
            0.0,
            1.0e15,
            "0 to 1e15 N/m",
        )?;
        in_range(
            "spring damping",
            desc.damping,
            0.0,
            1.0e15,
            "0 to 1e15 N·s/m",
        )?;
        let length = match desc.length {
            Some(l) => in_range("spring length", l, 0.0, MAX_COORDINATE, "0 to 1e9 m")?,
            None => (self.particles.position[desc.a.index()]
                - self.particles.position[desc.b.index()])
            .length(),
        };
        let springs = self.springs.get_or_insert_with(SpringSet::default);
        springs.springs.push(Spring {
            a: ids[0],
            b: ids[1],
            stiffness: desc.stiffness,
            damping: desc.damping,
            length,
        });
        let id = SpringId((springs.springs.len() - 1) as u32);
        self.invalidate();
        Ok(id)
    }
}
