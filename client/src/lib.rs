//! Quiver's headless client as a library: a sans-IO core ([`core::ClientCore`])
//! that takes bytes and `now` and hands back what to send, like the server's,
//! and a thin tokio + quinn driver for it ([`net::Connection`]).
//! Interpolation, prediction, bots and the load test build on it.

pub mod bot;
pub mod core;
pub mod net;
pub mod swarm;
