//! Resolving `[[collider]]` (static shapes), `[collision]` (settings) and
//! `[avatar]` (the player template, checked in full here since the engine
//! never sees it).

use glam::DVec3;

use super::SceneError;
use super::format_bodies::{
    AvatarShapeName, AvatarTable, ColliderKindName, ColliderTable, CollisionTable,
};
use super::model_bodies::{AvatarShape, AvatarTemplate, SceneCollider};
use super::resolve::Resolver;
use super::values::vec3;
use quiver_physics::Shape;
use quiver_physics::collision::CollisionSettings;

/// Most players an `[avatar]` may admit.
pub const MAX_PLAYERS: u32 = 65_536;

fn collider_keys(
    kind: ColliderKindName,
) -> (
    &'static str,
    &'static [&'static str],
    &'static [&'static str],
) {
    match kind {
        ColliderKindName::Plane => ("plane", &["point", "normal"], &[]),
        ColliderKindName::Box => (
            "box",
            &["center", "half_extents"],
            &["rotation", "rotation_degrees"],
        ),
        ColliderKindName::Capsule => ("capsule", &["a", "b", "radius"], &[]),
        ColliderKindName::Sphere => ("sphere", &["center", "radius"], &[]),
    }
}

impl Resolver<'_> {
    pub(super) fn collider(
        &self,
        i: usize,
        t: &ColliderTable,
    ) -> Result<SceneCollider, SceneError> {
        let path = format!("collider[{i}]");
        let (name, required, optional) = collider_keys(t.kind);
        let present = t.present_keys();
        if let Some(extra) = present
            .iter()
            .find(|k| !required.contains(k) && !optional.contains(k))
        {
            let keys: Vec<&str> = required.iter().chain(optional).copied().collect();
            return Err(self.error(
                format!("{path}.{extra}"),
                format!(
                    "`{extra}` is not a key of a {name} collider (its keys: kind, {}, material)",
                    keys.join(", ")
                ),
            ));
        }
        if let Some(missing) = required.iter().find(|k| !present.contains(k)) {
            return Err(self.error(
                format!("{path}.{missing}"),
                format!("missing: a {name} collider needs {}", required.join(", ")),
            ));
        }
        let need = |key: &str| self.error(format!("{path}.{key}"), "missing");
        let point = |key: &str, v: Option<[f64; 3]>| -> Result<DVec3, SceneError> {
            let v = vec3(v.ok_or_else(|| need(key))?);
            if !v.is_finite() {
                return Err(self.error(format!("{path}.{key}"), format!("must be finite, got {v}")));
            }
            Ok(v)
        };
        let positive = |key: &str, v: Option<f64>| -> Result<f64, SceneError> {
            let v = v.ok_or_else(|| need(key))?;
            if !(v.is_finite() && v > 0.0) {
                return Err(self.error(
                    format!("{path}.{key}"),
                    format!("must be a positive number of metres, got {v}"),
                ));
            }
            Ok(v)
        };
        let shape = match t.kind {
            ColliderKindName::Plane => {
                let normal = point("normal", t.normal)?;
                if !(normal.length() > 1.0e-9) {
                    return Err(self.error(format!("{path}.normal"), "the normal has zero length"));
                }
                Shape::HalfSpace {
                    point: point("point", t.point)?,
                    normal: normal.normalize(),
                }
            }
            ColliderKindName::Box => {
                let half_extents = point("half_extents", t.half_extents)?;
                if !(half_extents.min_element() > 0.0) {
                    return Err(self.error(
                        format!("{path}.half_extents"),
                        format!("every half extent must be positive, got {half_extents}"),
                    ));
                }
                Shape::Box {
                    center: point("center", t.center)?,
                    rotation: self.rotation(&path, t.rotation, t.rotation_degrees)?,
                    half_extents,
                }
            }
            ColliderKindName::Capsule => Shape::Capsule {
                a: point("a", t.a)?,
                b: point("b", t.b)?,
                radius: positive("radius", t.radius)?,
            },
            ColliderKindName::Sphere => Shape::Sphere {
                center: point("center", t.center)?,
                radius: positive("radius", t.radius)?,
            },
        };
        Ok(SceneCollider {
            shape,
            material: self.material(&path, t.material.as_ref())?,
        })
    }

    /// `[collision]` onto the defaults (ranges are checked when the scene is built).
    pub(super) fn collision(&self, t: Option<&CollisionTable>) -> CollisionSettings {
        let mut settings = CollisionSettings::default();
        if let Some(t) = t {
            settings.margin = t.margin.unwrap_or(settings.margin);
            settings.collide_connected = t.collide_connected.unwrap_or(settings.collide_connected);
            settings.restitution_threshold = t
                .restitution_threshold
                .unwrap_or(settings.restitution_threshold);
            settings.stack_mass_scaling =
                t.stack_mass_scaling.unwrap_or(settings.stack_mass_scaling);
        }
        settings
    }

    pub(super) fn avatar(&self, t: &AvatarTable) -> Result<AvatarTemplate, SceneError> {
        let path = "avatar";
        let positive = |key: &str, v: f64, max: f64| -> Result<f64, SceneError> {
            if !(v.is_finite() && v > 0.0 && v <= max) {
                return Err(self.error(
                    format!("{path}.{key}"),
                    format!("must be greater than 0 and at most {max}, got {v}"),
                ));
            }
            Ok(v)
        };
        let radius = positive("radius", t.radius, 100.0)?;
        let shape = match (t.shape, t.height) {
            (AvatarShapeName::Sphere, None) => AvatarShape::Sphere { radius },
            (AvatarShapeName::Sphere, Some(_)) => {
                return Err(self.error(
                    format!("{path}.height"),
                    "a sphere avatar has no height (only a capsule has)",
                ));
            }
            (AvatarShapeName::Capsule, None) => {
                return Err(self.error(
                    format!("{path}.height"),
                    "missing: a capsule avatar needs its total height",
                ));
            }
            (AvatarShapeName::Capsule, Some(height)) => {
                let height = positive("height", height, 100.0)?;
                if height <= 2.0 * radius {
                    return Err(self.error(
                        format!("{path}.height"),
                        format!(
                            "the total height {height} m must exceed the diameter {} m",
                            2.0 * radius
                        ),
                    ));
                }
                AvatarShape::Capsule { radius, height }
            }
        };
        if t.spawn.is_empty() {
            return Err(self.error(format!("{path}.spawn"), "give at least one spawn point"));
        }
        let mut spawn = Vec::with_capacity(t.spawn.len());
        for (k, p) in t.spawn.iter().enumerate() {
            let p = vec3(*p);
            if !p.is_finite() || p.abs().max_element() > quiver_physics::MAX_COORDINATE {
                return Err(self.error(
                    format!("{path}.spawn[{k}]"),
                    format!("a spawn point must be finite and within 1e9 m, got {p}"),
                ));
            }
            spawn.push(p);
        }
        let max_players = t.max_players.unwrap_or(64);
        if !(1..=MAX_PLAYERS).contains(&max_players) {
            return Err(self.error(
                format!("{path}.max_players"),
                format!("{max_players} is out of range: 1 to {MAX_PLAYERS}"),
            ));
        }
        Ok(AvatarTemplate {
            shape,
            mass: positive("mass", t.mass, 1.0e6)?,
            material: self.material(path, t.material.as_ref())?,
            spawn,
            max_players,
        })
    }
}
