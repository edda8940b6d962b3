//! Quiver's server: the `quiver-server` binary's commands as a library, so
//! that each command is a function that tests can call with a writer.
//!
//! - [`core`]: the authoritative server as a sans-IO state machine;
//! - [`simulate`]: run a scene headless and write the trajectory as CSV.

pub mod core;
pub mod schedule;
pub mod simulate;
