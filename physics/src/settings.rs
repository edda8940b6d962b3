//! World and solver settings, validated once at the boundary.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::error::{PhysicsError, finite_vec, in_range};

/// Smallest and largest step the engine accepts, in seconds.
pub const MIN_DT: f64 = 1.0e-6;
pub const MAX_DT: f64 = 1.0;
pub const MAX_ITERATIONS: u32 = 100_000;
pub const MAX_SUBSTEPS: u32 = 1_000;

/// How the constraint projections of one iteration are combined.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SolverKind {
    /// Projections in cascade, each seeing the ones before it (the seed's method).
    #[default]
    GaussSeidel,
    /// All projections computed from the same positions and applied together,
    /// each constraint's scaled by `relaxation` over the most active corrections
    /// on any of its particles (momentum kept); parallel over constraints.
    Jacobi,
}

/// The order in which a Gauss-Seidel iteration visits constraints.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ConstraintOrder {
    /// Each kind's constraints in independent batches (graph colouring), so one
    /// projection does not wait for the one before it.
    #[default]
    Batched,
    /// The order the constraints were added in.
    Sequential,
    /// Every iteration, the most violated constraint first (sorted; costs a
    /// sort). Saves no iterations on chains or stacks: docs/scenes.md, "Visiting order".
    MostViolatedFirst,
}

/// How [`crate::World::set_dt`] (and a change of substeps) rewrites the
/// previous positions when the integration step changes from `h` to `h'`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DtCorrection {
    /// The seed's correction plus the second-order term:
    /// `p_old' = p_now - (p_now - p_old) h'/h + a h' (h' - h) / 2`, with `a` the
    /// acceleration the integrator applied in the last substep. A particle under
    /// a constant acceleration keeps its exact trajectory across any change.
    #[default]
    Trajectory,
    /// The seed's correction alone, `p_old' = p_now (h - h')/h + p_old h'/h`:
    /// keeps the mean velocity of the last step, so under an acceleration `a`
    /// each change adds a velocity error of `a (h' - h) / 2`.
    Seed,
}

/// The knobs that trade speed for accuracy.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolverSettings {
    /// Most constraint iterations per substep.
    pub iterations: u32,
    /// Stop iterating once the largest violation met in an iteration is below this (m).
    /// 0 always runs every iteration, which keeps the cost of a step predictable.
    pub tolerance: f64,
    /// Substeps per step: each integrates `dt / substeps` and runs the iterations.
    pub substeps: u32,
    pub solver: SolverKind,
    pub order: ConstraintOrder,
    /// Jacobi only: the global relaxation factor; each constraint's correction is
    /// scaled by this over the most active corrections on any of its particles.
    pub relaxation: f64,
}

impl Default for SolverSettings {
    fn default() -> Self {
        Self {
            iterations: 10,
            tolerance: 0.0,
            substeps: 1,
            solver: SolverKind::GaussSeidel,
            order: ConstraintOrder::Batched,
            relaxation: 1.0,
        }
    }
}

impl SolverSettings {
    pub fn validate(&self) -> Result<(), PhysicsError> {
        in_range(
            "iterations",
            f64::from(self.iterations),
            0.0,
            f64::from(MAX_ITERATIONS),
            "0 to 100000",
        )?;
        in_range("tolerance", self.tolerance, 0.0, 1.0e3, "0 to 1000 m")?;
        in_range(
            "substeps",
            f64::from(self.substeps),
            1.0,
            f64::from(MAX_SUBSTEPS),
            "1 to 1000",
        )?;
        in_range(
            "relaxation",
            self.relaxation,
            1.0e-3,
            2.0,
            "greater than 0, at most 2",
        )?;
        Ok(())
    }
}

/// Everything about a world that is not its particles and constraints.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WorldSettings {
    /// Acceleration applied to every movable particle (m/s²).
    pub gravity: DVec3,
    /// Fraction of velocity lost per second, 0 (none) to 1 (all). The per-step factor
    /// is derived from this and the step, so the physical damping does not depend on dt.
    pub damping: f64,
    pub solver: SolverSettings,
    /// How a change of step rewrites the position history.
    #[serde(default)]
    pub dt_correction: DtCorrection,
}

impl Default for WorldSettings {
    fn default() -> Self {
        Self {
            gravity: DVec3::new(0.0, -9.81, 0.0),
            damping: 0.0,
            solver: SolverSettings::default(),
            dt_correction: DtCorrection::default(),
        }
    }
}

impl WorldSettings {
    /// The default settings with `substeps` × `iterations` per step.
    pub fn stepping(substeps: u32, iterations: u32) -> Self {
        Self {
            solver: SolverSettings {
                iterations,
                substeps,
                ..SolverSettings::default()
            },
            ..Self::default()
        }
    }

    pub fn validate(&self) -> Result<(), PhysicsError> {
        finite_vec("gravity", self.gravity)?;
        in_range(
            "gravity",
            self.gravity.length(),
            0.0,
            1.0e4,
            "|gravity| <= 1e4 m/s²",
        )?;
        in_range(
            "damping",
            self.damping,
            0.0,
            1.0,
            "0 to 1 (fraction lost per second)",
        )?;
        self.solver.validate()
    }
}

/// Refuses a step that is not a finite number in `[MIN_DT, MAX_DT]`.
pub fn validate_dt(dt: f64) -> Result<f64, PhysicsError> {
    in_range("dt", dt, MIN_DT, MAX_DT, "1e-6 s to 1 s")
}
