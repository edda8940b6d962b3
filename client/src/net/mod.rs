//! The client's thin tokio + quinn driver: it connects, opens the control
//! stream, and moves bytes and time between the connection and a
//! [`ClientCore`](crate::core::ClientCore). No game logic here.
//!
//! - [`verify`]: pinning the server's certificate (DER or SHA-256);
//! - [`connection`]: [`Connection`], the async API (events, inputs, leave).

pub mod connection;
mod error;
pub mod verify;

pub use connection::{ConnectOptions, Connection};
pub use error::NetError;
pub use verify::CertPin;
