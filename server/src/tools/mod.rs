//! The offline commands, which run the engine on a scene and import nothing
//! from [`crate::core`] or [`crate::net`]:
//!
//! - [`simulate`]: a scene stepped headless, every particle's position as CSV
//!   (with [`schedule`], a `--dt-schedule` of step changes);
//! - [`tradeoff`]: the solver knobs swept, cost against accuracy.

pub mod schedule;
pub mod simulate;
pub mod tradeoff;
