//! `Hello`: who may join. The protocol version, room, the admin token or a
//! connect token (when the server has a secret), then an avatar and `Welcome`.

use std::time::Duration;

use quiver_protocol::PROTOCOL_VERSION;
use quiver_protocol::control::{ServerControl, Welcome};
use quiver_protocol::token::TokenError;

use super::ServerCore;
use super::session::{ClientId, Phase};
use crate::auth::AuthError;

impl ServerCore {
    pub(super) fn hello(
        &mut self,
        client: ClientId,
        version: u32,
        name: String,
        token: Option<String>,
    ) {
        let phase = self.sessions.get(&client).map(|s| s.phase);
        if phase != Some(Phase::Connecting) {
            self.kick(client, "Hello sent twice");
            return;
        }
        if version != PROTOCOL_VERSION {
            self.counters.refused += 1;
            self.kick(
                client,
                &format!("protocol version {version} is not supported: this server speaks {PROTOCOL_VERSION}"),
            );
            return;
        }
        if self.players() >= self.config.max_clients {
            self.counters.refused += 1;
            let full = format!(
                "server full: {}/{} players",
                self.players(),
                self.config.max_clients
            );
            self.kick(client, &full);
            return;
        }
        let admin = match (&self.admin_token, &token) {
            (Some(expected), Some(given)) => {
                constant_time_eq(expected.as_bytes(), given.as_bytes())
            }
            _ => false,
        };
        // An admin is trusted by its own secret; everyone else needs a
        // connect token when the server has a secret.
        let (name, token_client_id) = match (&mut self.auth, admin) {
            (Some(auth), false) => {
                let admitted = match self.unix_time {
                    Some(now) => auth.admit(token.as_deref(), &name, client, now),
                    None => Err(AuthError::NoClock),
                };
                match admitted {
                    Ok(a) => (a.name, Some(a.client_id)),
                    Err(e) => {
                        self.count_auth_refusal(&e);
                        self.kick(client, &e.to_string());
                        return;
                    }
                }
            }
            _ => (name, None),
        };
        if let Some(session) = self.sessions.get_mut(&client) {
            // Set now so that every way out below releases the client id.
            session.token_client_id = token_client_id;
        }
        let avatar = match self.avatars.claim(&mut self.world, &self.config.avatar) {
            Ok(Some(avatar)) => avatar,
            Ok(None) | Err(_) => {
                self.counters.refused += 1;
                self.kick(client, "no avatar free");
                return;
            }
        };
        if let Some(session) = self.sessions.get_mut(&client) {
            session.phase = Phase::Playing;
            session.name = name;
            session.avatar = Some(avatar);
            session.admin = admin;
        }
        self.counters.joins += 1;
        let welcome = Welcome {
            version: PROTOCOL_VERSION,
            client_id: client,
            avatar: avatar.0,
            avatar_spec: self.config.avatar.spec,
            tick_hz: self.tick_hz,
            dt: self.world.dt(),
            snapshot_hz: self.config.snapshot_hz,
            tick: self.tick,
            scene_source: self.scene_source.clone(),
            scene: self.description.clone(),
        };
        self.send_control(client, &ServerControl::Welcome(welcome));
    }

    /// Closes connections still without a `Welcome` `hello_timeout` after
    /// they opened.
    pub(super) fn expire_unwelcomed(&mut self, now: Duration) {
        let timeout = self.config.hello_timeout;
        let late: Vec<ClientId> = self
            .sessions
            .values()
            .filter(|s| s.phase == Phase::Connecting)
            .filter(|s| now.saturating_sub(s.connected_at) > timeout)
            .map(|s| s.id)
            .collect();
        for client in late {
            self.counters.hello_timeouts += 1;
            let reason = format!("no Hello within {} s", timeout.as_secs_f64());
            self.kick(client, &reason);
        }
    }

    fn count_auth_refusal(&mut self, error: &AuthError) {
        let c = &mut self.counters;
        match error {
            AuthError::Missing => c.tokens_missing += 1,
            AuthError::Token(TokenError::Expired { .. }) => c.tokens_expired += 1,
            AuthError::Token(_) | AuthError::NameMismatch { .. } => c.tokens_invalid += 1,
            AuthError::Reused => c.tokens_reused += 1,
            AuthError::ClientIdInUse(_) => c.client_id_in_use += 1,
            AuthError::NoClock => c.refused += 1,
        }
    }
}

/// Compares without an early exit, so timing does not reveal a prefix.
fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}
