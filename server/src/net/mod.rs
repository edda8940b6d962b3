//! The server's thin tokio + quinn driver: it moves bytes and time between
//! QUIC connections and a [`ServerCore`](crate::core::ServerCore), and nothing
//! else (no game logic here).
//!
//! - [`tls`]: the self-signed identity in the data directory, TLS for QUIC;
//! - [`gate`]: who gets a handshake (QUIC Retry, per-source and setup limits);
//! - [`connection`]: a task per connection (handshake, control stream, datagrams);
//! - [`driver`]: [`Server`], the one task that owns the core: events, the tick
//!   timer, operator commands and shutdown in one `select!`;
//! - `backlog`: a connection's datagram queue, its size, and one that does
//!   not empty not added to;
//! - [`commands`]: operator commands from standard input;
//! - `log`: one log line per join, refusal, kick, leave and rate change;
//! - [`telemetry`]: what the tick loop publishes for readers outside it;
//! - [`agones`]: `--agones`, the server as an Agones GameServer;
//! - [`http`]: the HTTP endpoint (`--http`): health, readiness, metrics, and
//!   the router other modules add routes to;
//! - [`spectators`]: the spectator feed the driver publishes to, and
//!   [`live`]: a spectator's WebSocket (`/live`) and the viewer's routes.

pub mod agones;
mod backlog;
pub mod commands;
pub mod connection;
pub mod driver;
mod error;
pub mod gate;
pub mod http;
pub mod live;
mod log;
pub mod spectators;
pub mod telemetry;
pub mod tls;

pub use commands::{OperatorCommand, OperatorRequest};
pub use driver::{RunSummary, Server};
pub use error::NetError;
pub use gate::{GateLimits, RetryPolicy};
pub use http::HttpEndpoint;
pub use telemetry::{Published, Telemetry};
pub use tls::Identity;
