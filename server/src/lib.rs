//! Quiver's server: the `quiver-server` binary's commands as a library, so
//! that each command is a function that tests can call.
//!
//! - [`auth`]: connect tokens (who may join);
//! - [`core`]: the authoritative server as a sans-IO state machine;
//! - [`net`]: the thin tokio + quinn driver around it;
//! - [`serve`] and [`config`]: the `serve` command's settings (flags, file);
//! - [`simulate`]: run a scene headless and write the trajectory as CSV;
//! - [`state_file`]: `--state-file`, the world saved for a restart;
//! - [`tradeoff`]: sweep the solver knobs and measure cost against accuracy.

pub mod auth;
pub mod config;
pub mod core;
pub mod net;
pub mod schedule;
pub mod serve;
pub mod simulate;
pub mod state_file;
pub mod tradeoff;
