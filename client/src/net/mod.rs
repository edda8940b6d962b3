//! The client's thin tokio + quinn driver: it connects, opens the control
//! stream, and moves bytes and time between the connection and a
//! [`ClientCore`](crate::core::ClientCore). No game logic here.
//!
//! - [`verify`]: pinning the server's certificate (DER or SHA-256);
//! - [`connection`]: [`Connection`], the async API (events, inputs, leave);
//! - [`admin`]: one admin request over a session with the admin token.

pub mod admin;
pub mod connection;
mod error;
pub mod verify;

pub use admin::AdminError;
pub use connection::{ConnectOptions, Connection};
pub use error::NetError;
pub use verify::CertPin;

/// `host:port` or `IP:port` (what `--server` takes) to the first address it
/// names.
pub fn resolve(server: &str) -> Result<std::net::SocketAddr, NetError> {
    use std::net::ToSocketAddrs;
    let mut addrs = server
        .to_socket_addrs()
        .map_err(|source| NetError::Resolve {
            server: server.to_string(),
            source,
        })?;
    addrs
        .next()
        .ok_or_else(|| NetError::NoAddress(server.to_string()))
}

#[cfg(test)]
mod tests {
    #[test]
    fn host_names_and_addresses_resolve() {
        let local = super::resolve("localhost:4433").expect("localhost resolves");
        assert!(local.ip().is_loopback() && local.port() == 4433);
        let ip = super::resolve("127.0.0.1:9").expect("an address is one");
        assert_eq!(ip, std::net::SocketAddr::from(([127, 0, 0, 1], 9)));
        let error = super::resolve("localhost").expect_err("no port");
        assert!(
            error
                .to_string()
                .starts_with("--server localhost: not HOST:PORT")
        );
    }
}
