//! What connecting to or talking with a server can fail at.

/// Everything that can go wrong connecting or talking to a server.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    #[error("TLS setup: {0}")]
    Tls(#[from] rustls::Error),
    #[error("QUIC setup: {0}")]
    Quic(String),
    #[error("cannot open a local UDP socket: {0}")]
    Socket(#[source] std::io::Error),
    #[error("cannot connect to {addr}: {reason}")]
    Connect {
        addr: std::net::SocketAddr,
        reason: String,
    },
    #[error(
        "cannot connect to {addr}: fingerprint mismatch: the server presents {presented} \
         (expected {expected})"
    )]
    FingerprintMismatch {
        addr: std::net::SocketAddr,
        presented: String,
        expected: String,
    },
    #[error("cannot connect to {addr}: nothing listens there (the port is closed)")]
    NotListening { addr: std::net::SocketAddr },
    #[error("--server {server}: not HOST:PORT, or the host is unknown: {source}")]
    Resolve {
        server: String,
        #[source]
        source: std::io::Error,
    },
    #[error("--server {0}: the host has no address")]
    NoAddress(String),
    #[error("connection failed: {0}")]
    Connection(#[from] quinn::ConnectionError),
    #[error("the server does not take datagrams")]
    NoDatagrams,
    #[error("cannot read the certificate {path}: {source}")]
    CertFile {
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Protocol(#[from] quiver_protocol::ProtocolError),
    #[error("the connection is closed")]
    Closed,
}
