//! The built-in scenes, shared by the server, the tools, the tests and the
//! benchmarks. Each is a TOML file in `scenes/`, embedded at compile time.
//!
//! To add one: write `scenes/NAME.toml` and add a line to [`BUILTINS`].

use std::path::Path;

use super::{Scene, SceneError};

/// The scene used when none is named.
pub const DEFAULT: &str = "playground";

/// Every built-in scene: its name and its TOML text.
const BUILTINS: &[(&str, &str)] = &[
    ("playground", include_str!("../../scenes/playground.toml")),
    ("pendulum", include_str!("../../scenes/pendulum.toml")),
    (
        "hanging-chain",
        include_str!("../../scenes/hanging-chain.toml"),
    ),
    ("rope-bridge", include_str!("../../scenes/rope-bridge.toml")),
    ("mixed", include_str!("../../scenes/mixed.toml")),
    ("cloth-flag", include_str!("../../scenes/cloth-flag.toml")),
    (
        "ragdoll-drop",
        include_str!("../../scenes/ragdoll-drop.toml"),
    ),
    ("box-stack", include_str!("../../scenes/box-stack.toml")),
    ("pyramid", include_str!("../../scenes/pyramid.toml")),
    ("sphere-pile", include_str!("../../scenes/sphere-pile.toml")),
    ("balloon", include_str!("../../scenes/balloon.toml")),
    ("cubes-901", include_str!("../../scenes/cubes-901.toml")),
    ("arena-10k", include_str!("../../scenes/arena-10k.toml")),
];

/// The names of the built-in scenes, the default first.
pub fn names() -> impl ExactSizeIterator<Item = &'static str> + Clone {
    BUILTINS.iter().map(|(name, _)| *name)
}

/// The TOML text of built-in scene `name`.
pub fn builtin(name: &str) -> Option<&'static str> {
    BUILTINS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
}

/// A built-in scene by name, or else a scene file by path.
pub fn load_scene(name_or_path: &str) -> Result<Scene, SceneError> {
    if let Some(text) = builtin(name_or_path) {
        return Scene::from_str(text, name_or_path);
    }
    if Path::new(name_or_path).exists() {
        return Scene::load(name_or_path);
    }
    let known: Vec<&str> = names().collect();
    Err(SceneError::new(
        name_or_path,
        None,
        format!(
            "no built-in scene and no file of this name (built-in scenes: {})",
            known.join(", ")
        ),
    ))
}
