//! `Hello`: who may join. In order: a second `Hello` is refused, then a
//! protocol version other than ours, then a full server; a session that
//! presents the admin token is in; anyone else needs a valid connect token
//! when the server has a secret ([`Authenticator`]). The avatar comes after
//! (the core claims it), then the `Welcome`.
//!
//! Every refusal is a [`Refusal`]: its text is the `Kick` reason and it
//! names the counter it adds to, so the core refuses the same way whatever
//! the cause.

use quiver_protocol::PROTOCOL_VERSION;
use quiver_protocol::token::TokenError;

use super::auth::{AuthError, Authenticator};
use super::counters::Counters;
use super::session::{ClientId, Entry, Phase};
use super::sessions::Sessions;

/// What a `Hello` says.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Hello {
    pub version: u32,
    pub name: String,
    pub token: Option<String>,
}

/// Why a `Hello` was refused; the text is the `Kick` reason.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    #[error("Hello sent twice")]
    Twice,
    #[error("protocol version {0} is not supported: this server speaks {PROTOCOL_VERSION}")]
    Version(u32),
    #[error("server full: {players}/{max} players")]
    Full { players: usize, max: usize },
    #[error(transparent)]
    Auth(#[from] AuthError),
    #[error("no avatar free")]
    NoAvatar,
}

impl Refusal {
    /// Adds this refusal to its counter (a second `Hello` has none).
    pub fn count(&self, counters: &mut Counters) {
        let c = counters;
        match self {
            Refusal::Twice => {}
            Refusal::Version(_) | Refusal::Full { .. } | Refusal::NoAvatar => c.refused += 1,
            Refusal::Auth(error) => match error {
                AuthError::Missing => c.tokens_missing += 1,
                AuthError::Token(TokenError::Expired { .. }) => c.tokens_expired += 1,
                AuthError::Token(_) | AuthError::NameMismatch { .. } => c.tokens_invalid += 1,
                AuthError::Reused => c.tokens_reused += 1,
                AuthError::ClientIdInUse(_) => c.client_id_in_use += 1,
                AuthError::NoClock => c.refused += 1,
            },
        }
    }
}

/// The admin token, the connect-token authenticator, and the wall-clock
/// time that tokens' expiry is judged by (set by the driver: the core has
/// no clock of its own).
#[derive(Debug, Default)]
pub struct Admission {
    admin_token: Option<String>,
    /// Connect tokens required when set.
    auth: Option<Authenticator>,
    /// Unix seconds, as the driver last told it.
    unix_time: Option<u64>,
}

impl Admission {
    pub fn set_admin_token(&mut self, token: Option<String>) {
        self.admin_token = token;
    }

    pub fn set_authenticator(&mut self, auth: Option<Authenticator>) {
        self.auth = auth;
    }

    pub fn requires_token(&self) -> bool {
        self.auth.is_some()
    }

    pub fn set_unix_time(&mut self, unix_secs: u64) {
        self.unix_time = Some(unix_secs);
    }

    /// Checks `hello` from `client` against `sessions` and a room of
    /// `max_clients`. On success a connect token is spent and its client id
    /// bound to `client` until [`Admission::release`].
    pub fn admit(
        &mut self,
        client: ClientId,
        hello: Hello,
        sessions: &Sessions,
        max_clients: usize,
    ) -> Result<Entry, Refusal> {
        if sessions.get(client).map(|s| s.phase) != Some(Phase::Connecting) {
            return Err(Refusal::Twice);
        }
        if hello.version != PROTOCOL_VERSION {
            return Err(Refusal::Version(hello.version));
        }
        let players = sessions.players();
        if players >= max_clients {
            return Err(Refusal::Full {
                players,
                max: max_clients,
            });
        }
        let admin = match (&self.admin_token, &hello.token) {
            (Some(expected), Some(given)) => {
                constant_time_eq(expected.as_bytes(), given.as_bytes())
            }
            _ => false,
        };
        // An admin is trusted by its own secret; everyone else needs a
        // connect token when the server has a secret.
        let (name, token_client_id) = match (&mut self.auth, admin) {
            (Some(auth), false) => {
                let now = self.unix_time.ok_or(AuthError::NoClock)?;
                let admitted = auth.admit(hello.token.as_deref(), &hello.name, client, now)?;
                (admitted.name, Some(admitted.client_id))
            }
            _ => (hello.name, None),
        };
        Ok(Entry {
            name,
            admin,
            token_client_id,
        })
    }

    /// The session `client` holding connect-token id `token_client_id` ended.
    pub fn release(&mut self, token_client_id: Option<u64>, client: ClientId) {
        if let (Some(auth), Some(id)) = (&mut self.auth, token_client_id) {
            auth.release(id, client);
        }
    }
}

/// Compares without an early exit, so timing does not reveal a prefix.
pub(crate) fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}
