//! The wire protocol between `quiver-server` and its clients. Types and codecs
//! only: no sockets, no clock (the drivers own those).
//!
//! - ALPN [`ALPN`] and [`PROTOCOL_VERSION`] in the handshake (`Hello`).
//! - A reliable bidirectional QUIC stream carries [`control`] messages, each a
//!   length-prefixed bincode frame ([`framing`]).
//! - Unreliable QUIC datagrams carry per-tick traffic ([`datagram`]): client
//!   inputs and server snapshots, a snapshot split into parts that each fit one
//!   datagram and decode alone.
//! - A client pins the server's certificate by its SHA-256 ([`fingerprint`]).
//! - A snapshot's state and its bit-packed encoding are in [`snapshot`]; the
//!   static scene a `Welcome` describes in [`describe`]; connect tokens in
//!   [`token`]; what an input does to an avatar, the same on the server and in
//!   a client's prediction, in [`avatar`].
//!
//! Every decoder has a size limit and returns an error, never panics: a hostile
//! length prefix cannot make it allocate.

pub mod avatar;
pub mod codec;
pub mod control;
pub mod datagram;
pub mod describe;
pub mod fingerprint;
pub mod framing;
pub mod snapshot;
pub mod stats;
pub mod token;

pub use codec::ProtocolError;

/// The QUIC application protocol name.
pub const ALPN: &[u8] = b"quiver/1";

/// Bumped on every incompatible change of the messages.
pub const PROTOCOL_VERSION: u32 = 4;

/// Largest control frame accepted (bytes): a `Welcome` carries the scene.
pub const MAX_CONTROL_FRAME: usize = 16 * 1024 * 1024;

/// Largest datagram accepted (bytes). QUIC datagrams are below the path MTU.
pub const MAX_DATAGRAM: usize = 65_536;
