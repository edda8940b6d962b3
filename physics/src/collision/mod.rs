//! Collision detection: a linear broad phase ([`grid`]) whose sphere pairs
//! are kept across substeps as a neighbour list ([`pairs`]), and the narrow phase
//! that makes each substep's contacts ([`detect`]: sphere–sphere and
//! sphere–static, with swept tests against static geometry so fast particles
//! do not tunnel; [`hulls`]: rigid hulls against each other, static shapes
//! and spheres, by the polytope queries of [`polytope`]). The contacts are
//! constraints, solved with the others (`constraints/contact/`).

pub mod detect;
pub mod grid;
pub(crate) mod hulls;
pub(crate) mod pairs;
pub(crate) mod polytope;

pub use detect::CollisionSettings;
