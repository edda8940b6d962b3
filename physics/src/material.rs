//! Surface materials: friction and restitution.
//!
//! Friction is modelled as the seed says friction is modelled in PBD: not as a
//! force but positionally. On a contact that pushed two surfaces apart by a
//! depth `d`, the tangential displacement `t` of the substep is cancelled
//! entirely while `|t| < μs d` (static: the surfaces stick) and otherwise
//! reduced by `μk d` (kinetic: they slide), as in Macklin et al., "Unified
//! Particle Physics for Real-Time Applications" (2014). Velocity damping (the
//! world's `damping`) does the rest. Two materials combine as Box2D does:
//! friction `√(μ_a μ_b)`, restitution `max(e_a, e_b)`.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::error::{PhysicsError, in_range};

/// A surface material.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Static friction coefficient μs: tangential motion below `μs × depth` is stopped.
    pub static_friction: f64,
    /// Kinetic friction coefficient μk: sliding motion is reduced by `μk × depth`.
    pub kinetic_friction: f64,
    /// Restitution e: the normal speed after an impact is `e` times the speed before.
    pub restitution: f64,
}

impl Default for Material {
    fn default() -> Self {
        Self {
            static_friction: 0.5,
            kinetic_friction: 0.4,
            restitution: 0.0,
        }
    }
}

impl Material {
    pub fn validate(&self) -> Result<(), PhysicsError> {
        in_range(
            "static friction",
            self.static_friction,
            0.0,
            10.0,
            "0 to 10",
        )?;
        in_range(
            "kinetic friction",
            self.kinetic_friction,
            0.0,
            10.0,
            "0 to 10",
        )?;
        in_range("restitution", self.restitution, 0.0, 1.0, "0 to 1")?;
        Ok(())
    }

    /// The friction coefficients alone (what a contact projection reads).
    pub fn friction(&self) -> Friction {
        Friction {
            static_friction: self.static_friction,
            kinetic_friction: self.kinetic_friction,
        }
    }

    /// [`Friction::correction`] with this material's coefficients.
    #[inline]
    pub fn friction_correction(
        &self,
        relative: DVec3,
        n: DVec3,
        depth: f64,
        step_depth: f64,
    ) -> DVec3 {
        self.friction().correction(relative, n, depth, step_depth)
    }

    /// The material of a contact between `self` and `other`.
    pub fn combine(&self, other: &Material) -> Material {
        Material {
            static_friction: (self.static_friction * other.static_friction).sqrt(),
            kinetic_friction: (self.kinetic_friction * other.kinetic_friction).sqrt(),
            restitution: self.restitution.max(other.restitution),
        }
    }
}

/// The friction coefficients of a material.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Friction {
    pub static_friction: f64,
    pub kinetic_friction: f64,
}

impl Friction {
    /// The positional friction of one contact projection: `relative` is the
    /// relative displacement of the two sides over the substep, `n` the contact
    /// normal, `depth` the normal correction accumulated over the substep and
    /// `step_depth` this projection's share of it. Static friction cancels the
    /// whole tangential motion while it is below `μs · depth`; otherwise kinetic
    /// friction removes `μk · step_depth` of it (so `μk · depth` per substep).
    /// Returns the tangential displacement to cancel.
    #[inline]
    pub fn correction(&self, relative: DVec3, n: DVec3, depth: f64, step_depth: f64) -> DVec3 {
        let tangential = relative - n * relative.dot(n);
        let length = tangential.length();
        if length <= 0.0 || depth <= 0.0 {
            return DVec3::ZERO;
        }
        if length < self.static_friction * depth {
            tangential
        } else {
            tangential * (self.kinetic_friction * step_depth / length).min(1.0)
        }
    }
}
