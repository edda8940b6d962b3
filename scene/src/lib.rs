//! Scene files: TOML descriptions of a world, checked into a [`Scene`] and
//! built into a [`quiver_physics::World`]. The format is documented in `docs/scenes.md`.
//!
//! ```toml
//! [world]
//! dt = 0.01
//!
//! [[particle]]
//! name = "pivot"
//! position = [0, 2, 0]
//! mass = 0            # immovable
//!
//! [[particle]]
//! position = [1, 2, 0]
//! mass = 1
//!
//! [[constraint]]
//! kind = "distance"
//! a = "pivot"         # by name
//! b = 1               # or by index
//! ```
//!
//! Parsing is [`Scene::from_str`] (no I/O); [`Scene::load`] reads a file and
//! [`library::load_scene`] takes a built-in name or a path. Every error is a
//! [`SceneError`] naming the scene, the field (`constraint[3].b`) and the reason.

mod body;
mod body_build;
mod build;
mod collider;
mod constraint;
mod error;
mod format;
mod format_bodies;
pub mod library;
mod model;
mod model_bodies;
mod particle_ref;
mod resolve;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_bad_input;
mod values;

use std::path::Path;

pub use collider::MAX_PLAYERS;
pub use error::SceneError;
pub use model::{Scene, SceneConstraint, SceneParticle};
pub use model_bodies::{AvatarShape, AvatarTemplate, BodySpec, SceneBody, SceneCollider};
pub use resolve::DEFAULT_DT;

impl Scene {
    /// Parses and checks scene `text`; `source` (a path or a name) is used in errors.
    pub fn from_str(text: &str, source: &str) -> Result<Scene, SceneError> {
        resolve::parse(text, source)
    }

    /// Reads and parses the scene file at `path`.
    pub fn load(path: impl AsRef<Path>) -> Result<Scene, SceneError> {
        let path = path.as_ref();
        let source = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| SceneError::new(&source, None, format!("cannot read the file: {e}")))?;
        Self::from_str(&text, &source)
    }
}
