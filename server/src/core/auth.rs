//! Who may join: connect tokens checked against the server's secret, each
//! token used once, each client id in one session at a time. Sans-IO like the
//! core: the wall-clock time (unix seconds) is an argument.

use std::collections::HashMap;

use quiver_protocol::token::{self, MAC_LEN, TokenError, TokenSecret};

use super::session::ClientId;

/// Why a connect token did not admit a `Hello`; the text is the `Kick` reason.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AuthError {
    #[error("this server needs a connect token")]
    Missing,
    #[error(transparent)]
    Token(#[from] TokenError),
    #[error("this connect token was already used; ask for a fresh one")]
    Reused,
    #[error("client id {0} is already connected")]
    ClientIdInUse(u64),
    #[error("the name `{given}` is not the connect token's name `{token}`")]
    NameMismatch { given: String, token: String },
    #[error("the server's clock is not set; try again")]
    NoClock,
}

/// Who a token admitted.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Admitted {
    pub client_id: u64,
    pub name: String,
}

/// The server's side of connect tokens.
#[derive(Debug)]
pub struct Authenticator {
    secret: TokenSecret,
    /// MACs of tokens already presented, until they expire.
    used: HashMap<[u8; MAC_LEN], u64>,
    /// Token client ids with a session now, and that session.
    active: HashMap<u64, ClientId>,
}

impl Authenticator {
    pub fn new(secret: TokenSecret) -> Self {
        Self {
            secret,
            used: HashMap::new(),
            active: HashMap::new(),
        }
    }

    /// Checks `token` for a `Hello` naming `name` on `session` at `now` (unix
    /// seconds). On success the token is spent and its client id bound to
    /// `session` until [`Authenticator::release`].
    pub fn admit(
        &mut self,
        token: Option<&str>,
        name: &str,
        session: ClientId,
        now: u64,
    ) -> Result<Admitted, AuthError> {
        let text = token.ok_or(AuthError::Missing)?;
        let verified = token::verify(text, &self.secret, now)?;
        self.used.retain(|_, &mut expires| expires >= now);
        if self.used.contains_key(&verified.mac) {
            return Err(AuthError::Reused);
        }
        let claims = verified.claims;
        if self.active.contains_key(&claims.client_id) {
            return Err(AuthError::ClientIdInUse(claims.client_id));
        }
        if !claims.name.is_empty() && claims.name != name {
            return Err(AuthError::NameMismatch {
                given: name.to_string(),
                token: claims.name,
            });
        }
        self.used.insert(verified.mac, claims.expires);
        self.active.insert(claims.client_id, session);
        let name = if claims.name.is_empty() {
            name.to_string()
        } else {
            claims.name
        };
        Ok(Admitted {
            client_id: claims.client_id,
            name,
        })
    }

    /// The session holding `client_id` ended.
    pub fn release(&mut self, client_id: u64, session: ClientId) {
        if self.active.get(&client_id) == Some(&session) {
            self.active.remove(&client_id);
        }
    }

    /// Tokens remembered as used (they are forgotten once expired).
    pub fn used_tokens(&self) -> usize {
        self.used.len()
    }
}

#[cfg(test)]
mod tests {
    use quiver_protocol::token::TokenClaims;

    use super::*;

    fn secret() -> TokenSecret {
        TokenSecret::new(b"0123456789abcdef0123456789abcdef".to_vec()).expect("32 bytes")
    }

    fn token(client_id: u64, name: &str, expires: u64, nonce: u8) -> String {
        let claims = TokenClaims {
            client_id,
            name: name.into(),
            expires,
            nonce: [nonce; 16],
        };
        token::issue(&claims, &secret()).expect("issue")
    }

    #[test]
    fn a_token_admits_once_and_its_id_once_at_a_time() {
        let mut auth = Authenticator::new(secret());
        let first = token(7, "ada", 100, 1);
        let admitted = auth.admit(Some(&first), "ada", 1, 50).expect("valid");
        assert_eq!(
            admitted,
            Admitted {
                client_id: 7,
                name: "ada".into()
            }
        );
        assert_eq!(
            auth.admit(Some(&first), "ada", 2, 50),
            Err(AuthError::Reused)
        );
        let second = token(7, "ada", 100, 2);
        assert_eq!(
            auth.admit(Some(&second), "ada", 2, 50),
            Err(AuthError::ClientIdInUse(7))
        );
        auth.release(7, 1);
        assert!(auth.admit(Some(&second), "ada", 2, 50).is_ok());
    }

    #[test]
    fn missing_expired_forged_and_misnamed_tokens_are_refused() {
        let mut auth = Authenticator::new(secret());
        assert_eq!(auth.admit(None, "ada", 1, 0), Err(AuthError::Missing));
        let expired = token(1, "ada", 10, 1);
        assert!(matches!(
            auth.admit(Some(&expired), "ada", 1, 11),
            Err(AuthError::Token(TokenError::Expired { .. }))
        ));
        let other = TokenSecret::new(vec![9; 32]).expect("32 bytes");
        let claims = TokenClaims {
            client_id: 1,
            name: "ada".into(),
            expires: 100,
            nonce: [0; 16],
        };
        let forged = token::issue(&claims, &other).expect("issue");
        assert_eq!(
            auth.admit(Some(&forged), "ada", 1, 0),
            Err(AuthError::Token(TokenError::BadSignature))
        );
        let named = token(2, "ada", 100, 3);
        assert!(matches!(
            auth.admit(Some(&named), "eve", 1, 0),
            Err(AuthError::NameMismatch { .. })
        ));
        // A token with no name takes the Hello's.
        let anonymous = token(3, "", 100, 4);
        assert_eq!(
            auth.admit(Some(&anonymous), "bob", 1, 0).map(|a| a.name),
            Ok("bob".to_string())
        );
    }

    #[test]
    fn used_tokens_are_forgotten_once_expired() {
        let mut auth = Authenticator::new(secret());
        let short = token(1, "", 10, 1);
        auth.admit(Some(&short), "a", 1, 5).expect("valid");
        let long = token(2, "", 100, 2);
        auth.admit(Some(&long), "b", 2, 50).expect("valid");
        assert_eq!(auth.used_tokens(), 1);
    }
}
