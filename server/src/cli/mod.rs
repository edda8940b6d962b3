//! What the server's commands read and write besides the network:
//!
//! - [`serve`]: the `serve` settings (flags over [`config`] over defaults),
//!   the core built from them and resumed from the [`state_file`], the bound
//!   server;
//! - [`config`]: `--config FILE`, the serve settings as TOML;
//! - [`state_file`]: `--state-file`, the world saved for a restart, and
//!   `state-dump`;
//! - [`step_budget`]: the world's step measured before listening, against
//!   the tick (`--slow-world`);
//! - [`secrets`]: the connect-token secret and admin-token files;
//! - [`token`]: `quiver-server token`, a signed connect token;
//! - [`view`]: `quiver-server view`, an offline run in the viewer page, or its picture.

pub mod config;
pub mod secrets;
pub mod serve;
pub mod state_file;
pub mod step_budget;
pub mod token;
pub mod view;
