//! Quiver's physics engine: a particle world stepped with Verlet integration
//! and Position Based Dynamics, as in the course notes
//! `game-physics-lecture.md` (beside the repository, `../shared/seed/`):
//! velocities are implicit in (position, previous position), and every
//! constraint is enforced by the mass-weighted minimal displacement of its
//! particles. Rigid bodies, ropes, cloth, ragdolls and balloons are particles
//! plus constraints.
//!
//! Nothing in this crate does I/O or reads a clock: time comes in as arguments
//! (`dt`, and an optional [`StageClock`] for per-stage timings). The scene
//! format (`quiver-scene`), the wire protocol (`quiver-protocol`), the server,
//! the client and the tools all drive the same [`World`].

pub mod bodies;
pub mod builders;
pub mod collision;
pub mod constraints;
mod error;
pub mod material;
pub mod math;
mod particles;
pub mod rng;
mod settings;
pub mod shapes;
mod springs;
pub mod stats;
pub mod step;
mod world;

pub use error::PhysicsError;
pub use glam::{DQuat, DVec3};
pub use material::Material;
pub use particles::{MAX_COORDINATE, ParticleDesc, ParticleId, Particles};
pub use settings::{
    ConstraintOrder, DtCorrection, SolverKind, SolverSettings, WorldSettings, validate_dt,
};
pub use shapes::Shape;
pub use springs::{SpringDesc, SpringId};
pub use step::{StageClock, StageTimings, StepReport};
pub use world::{ColliderId, Energy, World};
