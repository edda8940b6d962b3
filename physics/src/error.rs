use thiserror::Error;

/// Everything the engine refuses at its API boundary. Nothing past the boundary
/// can fail: a step never errors and never produces NaN.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PhysicsError {
    /// A value that must be a finite number was NaN or infinite.
    #[error("{what} must be finite, got {value}")]
    NotFinite { what: &'static str, value: f64 },
    /// A value outside the range the engine accepts.
    #[error("{what} = {value} is out of range: {expected}")]
    OutOfRange {
        what: &'static str,
        value: f64,
        expected: &'static str,
    },
    /// A particle handle that this world never issued.
    #[error("unknown particle {index} (the world has {count} particles)")]
    UnknownParticle { index: u32, count: usize },
    /// A handle of another kind (pin, spring, ...) that this world never issued.
    #[error("unknown {what} {index} (the world has {count})")]
    UnknownHandle {
        what: &'static str,
        index: u32,
        count: usize,
    },
    /// A constraint whose particles or shape make it meaningless.
    #[error("invalid {kind} constraint: {reason}")]
    InvalidConstraint { kind: &'static str, reason: String },
    /// The world would exceed a hard size limit.
    #[error("too many {what}: the limit is {limit}")]
    TooMany { what: &'static str, limit: usize },
}

/// Checks that `value` is finite.
pub(crate) fn finite(what: &'static str, value: f64) -> Result<f64, PhysicsError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(PhysicsError::NotFinite { what, value })
    }
}

/// Checks that every component of `v` is finite.
pub(crate) fn finite_vec(what: &'static str, v: glam::DVec3) -> Result<glam::DVec3, PhysicsError> {
    for value in v.to_array() {
        finite(what, value)?;
    }
    Ok(v)
}

/// Checks that `value` is finite and within `[min, max]`.
pub(crate) fn in_range(
    what: &'static str,
    value: f64,
    min: f64,
    max: f64,
    expected: &'static str,
) -> Result<f64, PhysicsError> {
    finite(what, value)?;
    if value < min || value > max {
        return Err(PhysicsError::OutOfRange {
            what,
            value,
            expected,
        });
    }
    Ok(value)
}
