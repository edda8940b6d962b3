//! The server's thin tokio + quinn driver: it moves bytes and time between
//! QUIC connections and a [`ServerCore`](crate::core::ServerCore), and nothing
//! else (no game logic here).
//!
//! - [`tls`]: the self-signed identity in the data directory, TLS for QUIC;
//! - [`connection`]: a task per connection (handshake, control stream, datagrams);
//! - [`driver`]: [`Server`], the one task that owns the core: events, the tick
//!   timer, operator commands and shutdown in one `select!`;
//! - [`commands`]: operator commands from standard input.

pub mod commands;
pub mod connection;
pub mod driver;
pub mod tls;

use std::path::PathBuf;

pub use commands::{OperatorCommand, OperatorRequest};
pub use driver::{RunSummary, Server};
pub use tls::Identity;

/// Everything the driver can fail at.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    #[error("cannot {what} {}: {source}", path.display())]
    Io {
        path: PathBuf,
        what: &'static str,
        #[source]
        source: std::io::Error,
    },
    #[error("certificate: {0}")]
    Certificate(String),
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        addr: std::net::SocketAddr,
        #[source]
        source: std::io::Error,
    },
}
