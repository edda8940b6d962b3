//! Values shared by `[[body]]`, `[[collider]]` and `[avatar]`: materials,
//! rotations, positive numbers; each error names its field.

use glam::{DQuat, DVec3, EulerRot};

use super::SceneError;
use super::format_bodies::MaterialTable;
use super::resolve::{Resolver, what};
use quiver_physics::Material;

pub(super) fn vec3(v: [f64; 3]) -> DVec3 {
    DVec3::from_array(v)
}

impl Resolver<'_> {
    /// `material = { ... }` onto the default material, checked.
    pub(super) fn material(
        &self,
        path: &str,
        table: Option<&MaterialTable>,
    ) -> Result<Material, SceneError> {
        let Some(t) = table else {
            return Ok(Material::default());
        };
        let default = Material::default();
        let material = Material {
            static_friction: t.static_friction.unwrap_or(default.static_friction),
            kinetic_friction: t.kinetic_friction.unwrap_or(default.kinetic_friction),
            restitution: t.restitution.unwrap_or(default.restitution),
        };
        material.validate().map_err(|e| {
            let key = what(&e).replace(' ', "_");
            self.error(format!("{path}.material.{key}"), e.to_string())
        })?;
        Ok(material)
    }

    /// `rotation = [x, y, z, w]` (any non-zero length, normalised) or
    /// `rotation_degrees = [rx, ry, rz]` (applied about x, then y, then z);
    /// identity when neither, an error when both.
    pub(super) fn rotation(
        &self,
        path: &str,
        quaternion: Option<[f64; 4]>,
        degrees: Option<[f64; 3]>,
    ) -> Result<DQuat, SceneError> {
        match (quaternion, degrees) {
            (Some(_), Some(_)) => Err(self.error(
                format!("{path}.rotation_degrees"),
                "give `rotation` (a quaternion) or `rotation_degrees`, not both",
            )),
            (Some(q), None) => {
                let q = DQuat::from_array(q);
                if !q.is_finite() || !(q.length() > 1.0e-9) {
                    return Err(self.error(
                        format!("{path}.rotation"),
                        format!("a rotation quaternion [x, y, z, w] must be finite and not zero, got {q}"),
                    ));
                }
                Ok(q.normalize())
            }
            (None, Some(d)) => {
                if !d.iter().all(|v| v.is_finite()) {
                    return Err(self.error(
                        format!("{path}.rotation_degrees"),
                        "angles must be finite numbers of degrees",
                    ));
                }
                let [x, y, z] = d.map(f64::to_radians);
                // Extrinsic x, then y, then z: q = qz · qy · qx.
                Ok(DQuat::from_euler(EulerRot::ZYX, z, y, x))
            }
            (None, None) => Ok(DQuat::IDENTITY),
        }
    }

    /// An angle in degrees within `[0, 180]`, in radians.
    pub(super) fn degrees(&self, field: String, value: f64) -> Result<f64, SceneError> {
        if !(value.is_finite() && (0.0..=180.0).contains(&value)) {
            return Err(self.error(
                field,
                format!("{value} degrees is out of range: 0 to 180 degrees"),
            ));
        }
        Ok(value.to_radians())
    }

    /// The optional `name` of a body, not empty.
    pub(super) fn body_name(
        &self,
        path: &str,
        name: Option<&String>,
    ) -> Result<Option<String>, SceneError> {
        match name {
            Some(n) if n.is_empty() => {
                Err(self.error(format!("{path}.name"), "a name must not be empty"))
            }
            other => Ok(other.cloned()),
        }
    }
}
