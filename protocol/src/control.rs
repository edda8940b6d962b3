//! Control messages on the reliable stream.

use serde::{Deserialize, Serialize};

use crate::codec::{self, ProtocolError};
use crate::describe::SceneDescription;
use crate::framing;

/// Longest player name accepted (bytes of UTF-8).
pub const MAX_NAME: usize = 32;
/// Longest token accepted (bytes).
pub const MAX_TOKEN: usize = 1024;
/// Largest control frame a client may send: a `Hello` with the longest name
/// and token fits with room to spare (the server's `Welcome` is larger and
/// limited by [`crate::MAX_CONTROL_FRAME`]).
pub const MAX_CLIENT_CONTROL_FRAME: usize = 4096;

/// Client → server.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ClientControl {
    /// The first message: who is connecting.
    Hello {
        version: u32,
        name: String,
        /// A connect token ([`crate::token`]), which a server with a secret
        /// requires; `None` on open servers.
        token: Option<String>,
    },
    /// An operator's command; honoured only from an admin session.
    Admin(AdminCommand),
    /// Leaving.
    Bye,
    /// Round-trip probe: the server answers `Pong` with the same nonce at once.
    Ping { nonce: u64 },
}

/// What an admin may ask.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum AdminCommand {
    SetTickRate {
        hz: u32,
    },
    Kick {
        client: u32,
        reason: String,
    },
    /// Every session: id, name, state.
    Players,
    /// The server's `status` line.
    Status,
}

/// Server → client.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ServerControl {
    Welcome(Welcome),
    /// The tick rate changed; from `tick` on, the world steps with `dt`.
    TickRate {
        tick_hz: u32,
        dt: f64,
        tick: u64,
    },
    /// The server's own tick cost, for load tests (milliseconds), its
    /// process's CPU time so far (s; `None` where the platform does not say),
    /// which a load test divides by the player-seconds between two messages,
    /// and the snapshot datagrams it has queued for this client so far,
    /// which a load test holds the datagrams it received against.
    Stats {
        tick_ms_p50: f64,
        tick_ms_p99: f64,
        clients: u32,
        process_cpu_s: Option<f64>,
        snapshot_datagrams: u64,
    },
    /// The server closes this session; `reason` says why.
    Kick {
        reason: String,
    },
    /// The server is shutting down.
    Bye {
        reason: String,
    },
    /// The answer to `Ping`.
    Pong {
        nonce: u64,
    },
    /// The answer to an admin command: done (with what it did) or refused
    /// (with why).
    AdminReply {
        ok: bool,
        text: String,
    },
}

/// Everything a client needs to join.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Welcome {
    pub version: u32,
    pub client_id: u32,
    /// The particle that is this player's avatar.
    pub avatar: u32,
    /// What the avatar is and how inputs move it, for prediction.
    pub avatar_spec: crate::avatar::AvatarSpec,
    pub tick_hz: u32,
    pub dt: f64,
    pub snapshot_hz: u32,
    /// The server's tick when this was sent.
    pub tick: u64,
    /// The scene the server runs, as its TOML source, so a client can build the
    /// same world for prediction.
    pub scene_source: String,
    /// The scene's static description, for renderers.
    pub scene: SceneDescription,
}

/// Encodes a control message as one frame for the stream.
pub fn encode_frame<T: Serialize>(message: &T) -> Result<Vec<u8>, ProtocolError> {
    Ok(framing::frame(&codec::encode(message, "control message")?))
}

/// Decodes a client's control frame and checks its fields.
pub fn decode_client(frame: &[u8]) -> Result<ClientControl, ProtocolError> {
    let message: ClientControl =
        codec::decode(frame, MAX_CLIENT_CONTROL_FRAME, "client control message")?;
    if let ClientControl::Hello { name, token, .. } = &message {
        if name.len() > MAX_NAME {
            return Err(ProtocolError::Invalid {
                what: "player name",
                reason: format!("{} bytes, at most {MAX_NAME}", name.len()),
            });
        }
        if name.chars().any(char::is_control) {
            return Err(ProtocolError::Invalid {
                what: "player name",
                reason: "contains control characters".into(),
            });
        }
        if token.as_ref().is_some_and(|t| t.len() > MAX_TOKEN) {
            return Err(ProtocolError::Invalid {
                what: "token",
                reason: format!("longer than {MAX_TOKEN} bytes"),
            });
        }
    }
    Ok(message)
}

pub fn decode_server(frame: &[u8]) -> Result<ServerControl, ProtocolError> {
    codec::decode(frame, crate::MAX_CONTROL_FRAME, "server control message")
}
