//! Collision detection: a linear broad phase ([`grid`]) and the narrow phase
//! that makes each substep's contacts ([`detect`]: sphere–sphere and
//! sphere–static, with swept tests against static geometry so fast particles
//! do not tunnel; [`hulls`]: points entering rigid hulls). The contacts are
//! constraints, solved with the others (`constraints/contact/`).

pub mod detect;
pub mod grid;
pub mod hulls;

pub use detect::CollisionSettings;
