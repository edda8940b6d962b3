//! Quiver's server: the `quiver-server` binary's commands as a library, so
//! that each command is a function that tests can call.
//!
//! - [`core`]: the authoritative server as a sans-IO state machine;
//! - [`net`]: the thin tokio + quinn driver around it;
//! - [`serve`] and [`config`]: the `serve` command's settings (flags, file);
//! - [`simulate`]: run a scene headless and write the trajectory as CSV;
//! - [`tradeoff`]: sweep the solver knobs and measure cost against accuracy.

pub mod config;
pub mod core;
pub mod net;
pub mod schedule;
pub mod serve;
pub mod simulate;
pub mod tradeoff;
