//! Resolving one `[[body]]` table: the keys its kind takes, then its values
//! into a builder description. Numbers the builders check themselves (masses,
//! sizes, counts) are checked when the scene is built, and mapped back to their
//! key (`body_build.rs`).

use glam::DVec3;

use super::SceneError;
use super::format_bodies::{BodyKindName, BodyTable, ClothPinName};
use super::model_bodies::{BodySpec, SceneBody};
use super::resolve::Resolver;
use super::values::vec3;
use quiver_physics::builders::{
    BalloonDesc, ClothDesc, ClothPin, CubesDesc, Link, PileDesc, PyramidDesc, RagdollDesc,
    RopeDesc, SoftBoxDesc, SoftDesc,
};

/// Keys every body takes.
pub(crate) const COMMON: &[&str] = &["name", "material", "velocity", "angular_velocity"];

/// The keys each body kind takes besides `kind` and [`COMMON`]: (required, optional).
fn keys_of(kind: BodyKindName) -> (&'static [&'static str], &'static [&'static str]) {
    use BodyKindName as K;
    const ROTATION: [&str; 2] = ["rotation", "rotation_degrees"];
    match kind {
        K::Rope => (
            &["start", "end", "segments", "mass"],
            &["particle_radius", "pin_start", "pin_end"],
        ),
        K::Chain => (
            &["start", "end", "segments", "mass"],
            &["particle_radius", "pin_start", "pin_end", "slack"],
        ),
        K::Cloth => (
            &["origin", "columns", "rows", "spacing", "mass"],
            &["along", "across", "pin", "shear", "bend", "particle_radius"],
        ),
        K::Box => (&["position", "half_extents", "mass"], &ROTATION),
        K::Tetrahedron => (&["position", "size", "mass"], &ROTATION),
        K::Convex => (
            &["points", "mass"],
            &["position", "rotation", "rotation_degrees"],
        ),
        K::Sphere => (&["position", "radius", "mass"], &[]),
        K::Ragdoll => (
            &["position", "mass"],
            &["rotation", "rotation_degrees", "height", "min_joint_angle"],
        ),
        K::Balloon => (
            &["position", "radius", "mass"],
            &[
                "subdivisions",
                "pressure",
                "slack",
                "particle_radius",
                "deformation_damping",
            ],
        ),
        K::SoftBox => (
            &["position", "half_extents", "mass", "stiffness"],
            &["rotation", "rotation_degrees", "damping", "particle_radius"],
        ),
        K::SoftBalloon => (
            &["position", "radius", "mass", "stiffness"],
            &[
                "subdivisions",
                "pressure",
                "damping",
                "particle_radius",
                "deformation_damping",
            ],
        ),
        K::Pile => (
            &["count", "radius", "mass", "half_width"],
            &["wall_height", "seed"],
        ),
        K::Pyramid => (&["levels", "size", "mass"], &["position", "gap"]),
        K::Cubes => (
            &["count", "size", "mass"],
            &["position", "spacing", "height", "max_tilt", "seed"],
        ),
    }
}

impl Resolver<'_> {
    pub(super) fn body(&self, i: usize, t: &BodyTable) -> Result<SceneBody, SceneError> {
        let path = format!("body[{i}]");
        let kind = t.kind;
        let (required, optional) = keys_of(kind);
        let present = t.present_keys();
        if let Some(extra) = present
            .iter()
            .find(|k| !required.contains(k) && !optional.contains(k))
        {
            let keys: Vec<&str> = required
                .iter()
                .chain(optional)
                .chain(COMMON)
                .copied()
                .collect();
            return Err(self.error(
                format!("{path}.{extra}"),
                format!(
                    "`{extra}` is not a key of a {} body (its keys: kind, {})",
                    kind.name(),
                    keys.join(", ")
                ),
            ));
        }
        if let Some(missing) = required.iter().find(|k| !present.contains(k)) {
            return Err(self.error(
                format!("{path}.{missing}"),
                format!(
                    "missing: a {} body needs {}",
                    kind.name(),
                    required.join(", ")
                ),
            ));
        }
        let material = self.material(&path, t.material.as_ref())?;
        let spec = self.body_spec(&path, t, material)?;
        Ok(SceneBody {
            name: self.body_name(&path, t.name.as_ref())?,
            material,
            velocity: t.velocity.map(vec3),
            angular_velocity: self.angular_velocity(&path, t.angular_velocity)?,
            spec,
        })
    }

    /// `angular_velocity = [x, y, z]` (rad/s), finite.
    fn angular_velocity(
        &self,
        path: &str,
        value: Option<[f64; 3]>,
    ) -> Result<Option<DVec3>, SceneError> {
        let Some(w) = value.map(vec3) else {
            return Ok(None);
        };
        if !w.is_finite() {
            return Err(self.error(
                format!("{path}.angular_velocity"),
                format!("angular velocity {w} must be finite"),
            ));
        }
        Ok(Some(w))
    }

    fn body_spec(
        &self,
        path: &str,
        t: &BodyTable,
        material: quiver_physics::Material,
    ) -> Result<BodySpec, SceneError> {
        // Required keys are present from here on; a missing one is reported, never unwrapped.
        let need = |key: &str| self.error(format!("{path}.{key}"), "missing");
        let mass = t.mass.ok_or_else(|| need("mass"))?;
        let position = || t.position.map(vec3).ok_or_else(|| need("position"));
        let rotation = || self.rotation(path, t.rotation, t.rotation_degrees);
        let radius = || t.radius.ok_or_else(|| need("radius"));
        let size = || t.size.ok_or_else(|| need("size"));
        let half_extents = || t.half_extents.map(vec3).ok_or_else(|| need("half_extents"));
        let stiffness = || t.stiffness.ok_or_else(|| need("stiffness"));
        let count = || t.count.ok_or_else(|| need("count"));
        let balloon = || -> Result<BalloonDesc, SceneError> {
            Ok(BalloonDesc {
                subdivisions: t.subdivisions.unwrap_or(2),
                pressure: t.pressure.unwrap_or(1.0),
                slack: t.slack.unwrap_or(0.0),
                particle_radius: t.particle_radius,
                material,
                deformation_damping: t.deformation_damping.unwrap_or(0.0),
                ..BalloonDesc::new(position()?, radius()?, mass)
            })
        };
        use BodyKindName as K;
        Ok(match t.kind {
            K::Rope | K::Chain => BodySpec::Rope(RopeDesc {
                particle_radius: t.particle_radius.unwrap_or(0.0),
                link: if t.kind == K::Rope {
                    Link::Rod
                } else {
                    Link::Chain
                },
                slack: t.slack.unwrap_or(0.0),
                pin_start: t.pin_start.unwrap_or(false),
                pin_end: t.pin_end.unwrap_or(false),
                ..RopeDesc::new(
                    vec3(t.start.ok_or_else(|| need("start"))?),
                    vec3(t.end.ok_or_else(|| need("end"))?),
                    t.segments.ok_or_else(|| need("segments"))?,
                    mass,
                )
            }),
            K::Cloth => BodySpec::Cloth(ClothDesc {
                along: t.along.map_or(DVec3::X, vec3),
                across: t.across.map_or(DVec3::Z, vec3),
                particle_radius: t.particle_radius.unwrap_or(0.0),
                shear: t.shear.unwrap_or(true),
                bend: t.bend.unwrap_or(false),
                pin: match t.pin.unwrap_or(ClothPinName::None) {
                    ClothPinName::None => ClothPin::None,
                    ClothPinName::Corners => ClothPin::Corners,
                    ClothPinName::Edge => ClothPin::Edge,
                },
                ..ClothDesc::new(
                    vec3(t.origin.ok_or_else(|| need("origin"))?),
                    t.columns.ok_or_else(|| need("columns"))?,
                    t.rows.ok_or_else(|| need("rows"))?,
                    t.spacing.ok_or_else(|| need("spacing"))?,
                    mass,
                )
            }),
            K::Box => BodySpec::Box {
                centre: position()?,
                half_extents: half_extents()?,
                rotation: rotation()?,
                mass,
            },
            K::Tetrahedron => BodySpec::Tetrahedron {
                centre: position()?,
                size: size()?,
                rotation: rotation()?,
                mass,
            },
            K::Convex => BodySpec::Convex {
                centre: t.position.map_or(DVec3::ZERO, vec3),
                points: t
                    .points
                    .as_deref()
                    .ok_or_else(|| need("points"))?
                    .iter()
                    .map(|p| vec3(*p))
                    .collect(),
                rotation: rotation()?,
                mass,
            },
            K::Sphere => BodySpec::Sphere {
                centre: position()?,
                radius: radius()?,
                mass,
            },
            K::Ragdoll => {
                let mut desc = RagdollDesc::new(position()?, mass);
                desc.rotation = rotation()?;
                desc.material = material;
                desc.height = t.height.unwrap_or(desc.height);
                if let Some(angle) = t.min_joint_angle {
                    desc.min_joint_angle =
                        self.degrees(format!("{path}.min_joint_angle"), angle)?;
                }
                BodySpec::Ragdoll(desc)
            }
            K::Balloon => BodySpec::Balloon(balloon()?),
            K::SoftBalloon => BodySpec::SoftBalloon(
                balloon()?,
                SoftDesc {
                    stiffness: stiffness()?,
                    damping: t.damping.unwrap_or(0.0),
                },
            ),
            K::SoftBox => BodySpec::SoftBox(SoftBoxDesc {
                centre: position()?,
                half_extents: half_extents()?,
                rotation: rotation()?,
                mass,
                particle_radius: t.particle_radius,
                material,
                springs: SoftDesc {
                    stiffness: stiffness()?,
                    damping: t.damping.unwrap_or(0.0),
                },
            }),
            K::Pile => BodySpec::Pile(PileDesc {
                count: count()?,
                radius: radius()?,
                mass,
                half_width: t.half_width.ok_or_else(|| need("half_width"))?,
                wall_height: t.wall_height.unwrap_or(2.0),
                seed: t.seed.unwrap_or(0),
                material,
            }),
            K::Pyramid => {
                let size = size()?;
                BodySpec::Pyramid(PyramidDesc {
                    base: t.position.map_or(DVec3::ZERO, vec3),
                    levels: t.levels.ok_or_else(|| need("levels"))?,
                    size,
                    gap: t.gap.unwrap_or(0.05 * size),
                    mass,
                    material,
                })
            }
            K::Cubes => {
                let size = size()?;
                let tilt = self.degrees(format!("{path}.max_tilt"), t.max_tilt.unwrap_or(30.0))?;
                BodySpec::Cubes(CubesDesc {
                    centre: t.position.map_or(DVec3::ZERO, vec3),
                    count: count()?,
                    size,
                    spacing: t.spacing.unwrap_or(2.0 * size),
                    height: t.height.unwrap_or(size),
                    max_tilt: tilt,
                    seed: t.seed.unwrap_or(0),
                    mass,
                    material,
                })
            }
        })
    }
}
