//! [`SceneError`]: every refusal names the scene, the field and the reason.

use std::fmt;

use thiserror::Error;

use quiver_physics::PhysicsError;

/// Why a scene could not be read, checked or built.
///
/// Displayed as `SCENE: FIELD (line L, column C): REASON`, where the field is a
/// path into the file such as `constraint[3].b` (indices from 0, in file order),
/// and the line and column (from 1) are given when the TOML parser knows them.
#[derive(Clone, Debug, PartialEq, Error)]
#[error("{scene}: {}{reason}", Location(self))]
pub struct SceneError {
    /// The file path or built-in name the scene came from.
    pub scene: String,
    /// The field path, e.g. `particle[2].mass`; `None` for the file as a whole.
    pub field: Option<String>,
    /// 1-based line and column in the TOML text, when known.
    pub line_column: Option<(usize, usize)>,
    pub reason: String,
}

impl SceneError {
    pub(crate) fn new(scene: &str, field: Option<String>, reason: impl Into<String>) -> Self {
        Self {
            scene: scene.to_owned(),
            field,
            line_column: None,
            reason: reason.into(),
        }
    }

    /// An error about `field` (a path such as `world.dt`).
    pub(crate) fn at(scene: &str, field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::new(scene, Some(field.into()), reason)
    }

    /// The engine refused a value that came from `field`.
    pub(crate) fn physics(scene: &str, field: impl Into<String>, error: &PhysicsError) -> Self {
        Self::at(scene, field, error.to_string())
    }

    /// Attaches the line and column of byte `offset` in `text`.
    pub(crate) fn with_offset(mut self, text: &str, offset: usize) -> Self {
        self.line_column = Some(line_column(text, offset));
        self
    }
}

/// `FIELD (line L, column C): `, or whichever parts are known.
struct Location<'a>(&'a SceneError);

impl fmt::Display for Location<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (&self.0.field, self.0.line_column) {
            (Some(field), Some((line, column))) => {
                write!(f, "{field} (line {line}, column {column}): ")
            }
            (Some(field), None) => write!(f, "{field}: "),
            (None, Some((line, column))) => write!(f, "line {line}, column {column}: "),
            (None, None) => Ok(()),
        }
    }
}

/// The 1-based line and column (in characters) of byte `offset` in `text`.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut end = offset.min(text.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let before = &text[..end];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before[line_start..].chars().count() + 1;
    (line, column)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_column_are_one_based() {
        let text = "a = 1\nbé = 2\n";
        assert_eq!(line_column(text, 0), (1, 1));
        assert_eq!(line_column(text, 6), (2, 1));
        // "bé " is 4 bytes but 3 characters.
        assert_eq!(line_column(text, 10), (2, 4));
        assert_eq!(line_column(text, 1000), (3, 1));
    }

    #[test]
    fn display_names_scene_field_and_reason() {
        let e = SceneError::at("s.toml", "world.dt", "must be positive");
        assert_eq!(e.to_string(), "s.toml: world.dt: must be positive");
        let e = SceneError::new("s.toml", None, "bad").with_offset("x\ny", 2);
        assert_eq!(e.to_string(), "s.toml: line 2, column 1: bad");
    }
}
