//! Quiver's server: the `quiver-server` binary's commands as a library, so
//! that each command is a function that tests can call with a writer.
//!
//! - [`simulate`]: run a scene headless and write the trajectory as CSV.

pub mod schedule;
pub mod simulate;
