//! Contact constraints: what the narrow phase (`collision/`) finds each
//! substep, solved here with the other constraints. Generating contacts and
//! solving them are apart, as in rapier and Box2D: this module knows nothing of
//! grids or hulls' search, the narrow phase nothing of projections.
//!
//! - [`sphere`]: sphere–sphere, the seed's "at least `r_a + r_b` apart";
//! - [`statics`]: a sphere against a static collider's surface;
//! - [`body`]: two features (vertices, edges, faces of rigid hulls, spheres,
//!   static shapes) held apart along the normal the narrow phase found.
//!
//! Each contact keeps the normal correction accumulated over the substep's
//! iterations (`depth`), which positional friction ([`crate::material`]) is
//! measured against: static friction holds while the tangential motion of the
//! substep is below `μs · depth` and then cancels all of it (idempotent from one
//! iteration to the next); kinetic friction removes `μk` times each iteration's
//! own normal correction, so over the substep it removes `μk · depth`.

pub mod body;
pub(crate) mod local;
pub mod sphere;
pub mod statics;

pub use body::{BodyContact, BodyContactSet, FeatureId, LOOSE, Side};
pub(crate) use local::Local;
pub use sphere::{Contact, ContactSet, Contacts};
pub(crate) use sphere::{NewContact, Pair};
pub use statics::{StaticContact, StaticContactSet};
