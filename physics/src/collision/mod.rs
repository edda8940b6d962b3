//! Collisions: a linear broad phase, sphere–sphere and sphere–static contacts
//! with positional friction and restitution, and swept tests against static
//! geometry so fast particles do not tunnel.

pub mod contacts;
pub mod detect;
pub mod faces;
pub mod grid;
mod local;
pub mod material;
pub mod shapes;

pub use detect::CollisionSettings;
pub use material::Material;
pub use shapes::Shape;
