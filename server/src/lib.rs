//! Quiver's server: the `quiver-server` binary's commands as a library, so
//! that each command is a function that tests can call.
//!
//! - [`core`]: the authoritative server as a sans-IO state machine;
//! - [`net`]: the thin tokio + quinn driver around it;
//! - [`cli`]: what the commands read and write besides the network: the
//!   `serve` settings (flags, config file), the state file, the secret files
//!   and connect tokens;
//! - [`tools`]: the offline commands (`simulate`, `tradeoff`), which use the
//!   engine and the scenes but nothing of `core` or `net`.
//!
//! Each module uses only those above it in this list (`cli` drives `net`
//! and `core`), so there is no circle among them.

pub mod cli;
pub mod core;
pub mod net;
pub mod tools;
