//! Resolving one `[[constraint]]` table: the keys its kind takes, its particle
//! references, and the checks that need no engine (angles in degrees, volume cells).

use glam::DVec3;

use super::SceneError;
use super::format::{ConstraintTable, ParticleRef};
use super::model::{ParticleSlot, SceneConstraint};
use super::resolve::Resolver;
use quiver_physics::constraints::ConstraintKind;

/// The keys each constraint kind takes besides `kind`: (required, optional).
fn keys_of(kind: ConstraintKind) -> (&'static [&'static str], &'static [&'static str]) {
    match kind {
        ConstraintKind::Distance | ConstraintKind::MinDistance | ConstraintKind::MaxDistance => {
            (&["a", "b"], &["length"])
        }
        ConstraintKind::Angle => (&["a", "b", "c"], &["min", "max"]),
        ConstraintKind::Pin => (&["particle"], &["position"]),
        ConstraintKind::Plane => (&["point", "normal"], &["particles"]),
        ConstraintKind::Coplanar | ConstraintKind::Collinear => (&["particles"], &[]),
        ConstraintKind::Volume => (&["particles"], &["triangles", "tetrahedra", "volume"]),
    }
}

impl Resolver<'_> {
    /// Triangles or tetrahedra at `path`, whose corners must be among `members`.
    fn cells<const N: usize>(
        &self,
        path: &str,
        cells: &[[ParticleRef; N]],
        members: &[ParticleSlot],
    ) -> Result<Vec<[ParticleSlot; N]>, SceneError> {
        let mut out = Vec::with_capacity(cells.len());
        for (k, cell) in cells.iter().enumerate() {
            let mut ids = [ParticleSlot::File(quiver_physics::ParticleId(0)); N];
            for (corner, r) in cell.iter().enumerate() {
                let field = format!("{path}[{k}][{corner}]");
                let id = self.id(&field, r)?;
                if !members.contains(&id) {
                    return Err(self.error(
                        field,
                        format!("{id} is not in this constraint's `particles`"),
                    ));
                }
                ids[corner] = id;
            }
            out.push(ids);
        }
        Ok(out)
    }

    pub(super) fn constraint(
        &self,
        i: usize,
        c: &ConstraintTable,
    ) -> Result<SceneConstraint<ParticleSlot>, SceneError> {
        let path = format!("constraint[{i}]");
        let kind = c.kind;
        let (required, optional) = keys_of(kind);
        let present = c.present_keys();
        let all_keys = || {
            let keys: Vec<&str> = required.iter().chain(optional).copied().collect();
            keys.join(", ")
        };
        if let Some(extra) = present
            .iter()
            .find(|k| !required.contains(k) && !optional.contains(k))
        {
            return Err(self.error(
                format!("{path}.{extra}"),
                format!(
                    "`{extra}` is not a key of a {} constraint (its keys: kind, {})",
                    kind.name(),
                    all_keys()
                ),
            ));
        }
        if let Some(missing) = required.iter().find(|k| !present.contains(k)) {
            return Err(self.error(
                format!("{path}.{missing}"),
                format!(
                    "missing: a {} constraint needs {}",
                    kind.name(),
                    required.join(", ")
                ),
            ));
        }
        // Required keys are present from here on; a missing one is reported, never unwrapped.
        let need = |key: &str| self.error(format!("{path}.{key}"), "missing");
        let vec = |v: [f64; 3]| DVec3::from_array(v);
        Ok(match kind {
            ConstraintKind::Distance
            | ConstraintKind::MinDistance
            | ConstraintKind::MaxDistance => {
                let (a, b) = (
                    c.a.as_ref().ok_or_else(|| need("a"))?,
                    c.b.as_ref().ok_or_else(|| need("b"))?,
                );
                let ids = self.distinct(&path, &[("a", a), ("b", b)])?;
                let (a, b, length) = (ids[0], ids[1], c.length);
                match kind {
                    ConstraintKind::Distance => SceneConstraint::Distance { a, b, length },
                    ConstraintKind::MinDistance => SceneConstraint::MinDistance { a, b, length },
                    _ => SceneConstraint::MaxDistance { a, b, length },
                }
            }
            ConstraintKind::Angle => {
                let a = c.a.as_ref().ok_or_else(|| need("a"))?;
                let b = c.b.as_ref().ok_or_else(|| need("b"))?;
                let cc = c.c.as_ref().ok_or_else(|| need("c"))?;
                let ids = self.distinct(&path, &[("a", a), ("b", b), ("c", cc)])?;
                let (min, max) = self.angle_range(&path, c.min, c.max)?;
                SceneConstraint::Angle {
                    a: ids[0],
                    b: ids[1],
                    c: ids[2],
                    min,
                    max,
                }
            }
            ConstraintKind::Pin => {
                let r = c.particle.as_ref().ok_or_else(|| need("particle"))?;
                SceneConstraint::Pin {
                    particle: self.id(&format!("{path}.particle"), r)?,
                    position: c.position.map(vec),
                }
            }
            ConstraintKind::Plane => SceneConstraint::Plane {
                point: vec(c.point.ok_or_else(|| need("point"))?),
                normal: vec(c.normal.ok_or_else(|| need("normal"))?),
                particles: match &c.particles {
                    Some(refs) => Some(self.list(&format!("{path}.particles"), refs)?),
                    None => None,
                },
            },
            ConstraintKind::Coplanar | ConstraintKind::Collinear => {
                let refs = c.particles.as_deref().ok_or_else(|| need("particles"))?;
                let particles = self.list(&format!("{path}.particles"), refs)?;
                let least = if kind == ConstraintKind::Coplanar {
                    4
                } else {
                    3
                };
                if particles.len() < least {
                    return Err(self.error(
                        format!("{path}.particles"),
                        format!(
                            "a {} constraint needs at least {least} particles, got {}",
                            kind.name(),
                            particles.len()
                        ),
                    ));
                }
                if kind == ConstraintKind::Coplanar {
                    SceneConstraint::Coplanar { particles }
                } else {
                    SceneConstraint::Collinear { particles }
                }
            }
            ConstraintKind::Volume => self.volume(&path, c)?,
        })
    }

    /// `min` and `max` in degrees (defaults 0 and 180), checked, in radians.
    fn angle_range(
        &self,
        path: &str,
        min: Option<f64>,
        max: Option<f64>,
    ) -> Result<(f64, f64), SceneError> {
        if min.is_none() && max.is_none() {
            return Err(self.error(
                format!("{path}.min"),
                "an angle constraint needs min or max (degrees)",
            ));
        }
        let check = |key: &str, value: f64| {
            if !value.is_finite() {
                Err(self.error(
                    format!("{path}.{key}"),
                    format!("must be finite, got {value}"),
                ))
            } else if !(0.0..=180.0).contains(&value) {
                Err(self.error(
                    format!("{path}.{key}"),
                    format!("{value} degrees is out of range: 0 to 180 degrees"),
                ))
            } else {
                Ok(value)
            }
        };
        let min = check("min", min.unwrap_or(0.0))?;
        let max = check("max", max.unwrap_or(180.0))?;
        if min > max {
            return Err(self.error(
                format!("{path}.min"),
                format!("min ({min} degrees) is greater than max ({max} degrees)"),
            ));
        }
        Ok((min.to_radians(), max.to_radians()))
    }

    fn volume(
        &self,
        path: &str,
        c: &ConstraintTable,
    ) -> Result<SceneConstraint<ParticleSlot>, SceneError> {
        let refs = c.particles.as_deref().unwrap_or_default();
        let particles = self.list(&format!("{path}.particles"), refs)?;
        if particles.len() < 4 {
            return Err(self.error(
                format!("{path}.particles"),
                format!(
                    "a volume constraint needs at least 4 particles, got {}",
                    particles.len()
                ),
            ));
        }
        let triangles = self.cells(
            &format!("{path}.triangles"),
            c.triangles.as_deref().unwrap_or_default(),
            &particles,
        )?;
        let tetrahedra = self.cells(
            &format!("{path}.tetrahedra"),
            c.tetrahedra.as_deref().unwrap_or_default(),
            &particles,
        )?;
        if triangles.is_empty() && tetrahedra.is_empty() && particles.len() != 4 {
            return Err(self.error(
                format!("{path}.triangles"),
                "give `triangles` (a closed mesh) or `tetrahedra`; without them `particles` must be exactly 4 (one tetrahedron)",
            ));
        }
        if let Some(v) = c.volume
            && !(v.is_finite() && v > 0.0)
        {
            return Err(self.error(
                format!("{path}.volume"),
                format!("the rest volume must be a positive number of m³, got {v}"),
            ));
        }
        Ok(SceneConstraint::Volume {
            particles,
            triangles,
            tetrahedra,
            volume: c.volume,
        })
    }
}
