//! Quiver's shared core: the particle physics engine and (later) the wire protocol.
//!
//! Nothing in this crate does I/O or reads a clock: time comes in as arguments
//! (`dt`, and an optional [`StageClock`] for per-stage timings), bytes come in as
//! slices. The server, the client and the tools all drive the same [`World`].
//!
//! The physics is Verlet integration plus Position Based Dynamics, as in the
//! course notes in `shared/seed/game-physics-lecture.md`: velocities are implicit
//! in (position, previous position), and every constraint is enforced by the
//! mass-weighted minimal displacement of its particles.

pub mod avatar;
pub mod bodies;
pub mod builders;
pub mod collision;
pub mod constraints;
mod error;
pub mod math;
mod particles;
pub mod protocol;
pub mod rng;
pub mod scene;
mod settings;
mod springs;
pub mod stats;
pub mod step;
mod world;

pub use error::PhysicsError;
pub use glam::{DQuat, DVec3};
pub use particles::{ParticleDesc, ParticleId, Particles};
pub use settings::{ConstraintOrder, SolverKind, SolverSettings, WorldSettings};
pub use springs::{SpringDesc, SpringId};
pub use step::{StageClock, StageTimings, StepReport};
pub use world::{ColliderId, Energy, World};
