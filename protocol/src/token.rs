//! Connect tokens, as netcode.io does it: a backend that shares a secret with
//! the dedicated server hands a player a short-lived token naming the client id
//! and player name it admits; the server checks the signature, the expiry and
//! that it has not seen the token before.
//!
//! A token is lower-case hex of `[FORMAT, claims (bincode), HMAC-SHA256]`, the
//! MAC over everything before it. The MAC is checked (in constant time, by
//! `hmac`'s `verify_slice`) before the claims are decoded, so a forged token
//! is refused without its contents being read. Time is an argument (unix
//! seconds): nothing here reads a clock.

use hmac::{Hmac, Mac};
use serde::{Deserialize, Serialize};
use sha2::Sha256;

use crate::codec;
use crate::control::{MAX_NAME, MAX_TOKEN};
use crate::fingerprint;

type HmacSha256 = Hmac<Sha256>;

/// The first byte of every token; bumped when the layout changes.
pub const FORMAT: u8 = 1;
/// Bytes of the MAC at the end of a token.
pub const MAC_LEN: usize = 32;
/// The shortest secret accepted (bytes): as long as the MAC.
pub const MIN_SECRET: usize = 32;
/// The longest lifetime a token may be issued with (one day).
pub const MAX_TTL_SECS: u64 = 86_400;

/// What a token admits.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct TokenClaims {
    /// The player's id at the backend; one session per id at a time.
    pub client_id: u64,
    /// The player's name; a `Hello` must carry the same one.
    pub name: String,
    /// Unix seconds after which the token is refused.
    pub expires: u64,
    /// Random bytes, so that two tokens with equal claims differ.
    pub nonce: [u8; 16],
}

/// Why a token was refused or could not be made.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TokenError {
    #[error("the connect token is malformed: {0}")]
    Malformed(String),
    #[error("the connect token's signature is not valid (forged, or signed with another secret)")]
    BadSignature,
    #[error("the connect token expired {} s ago", now.saturating_sub(*expires))]
    Expired { expires: u64, now: u64 },
    #[error("the secret is {len} bytes; at least {MIN_SECRET} are needed")]
    ShortSecret { len: usize },
    #[error("invalid token request: {0}")]
    Invalid(String),
}

/// The key shared by the token issuer and the server. Its `Debug` does not
/// print it.
#[derive(Clone)]
pub struct TokenSecret(Vec<u8>);

impl std::fmt::Debug for TokenSecret {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "TokenSecret({} bytes)", self.0.len())
    }
}

impl TokenSecret {
    /// The secret as given (a secret file's bytes); at least [`MIN_SECRET`].
    pub fn new(bytes: Vec<u8>) -> Result<Self, TokenError> {
        if bytes.len() < MIN_SECRET {
            return Err(TokenError::ShortSecret { len: bytes.len() });
        }
        Ok(Self(bytes))
    }

    fn mac(&self) -> HmacSha256 {
        // HMAC takes keys of any length; this cannot fail.
        <HmacSha256 as Mac>::new_from_slice(&self.0).unwrap_or_else(|_| unreachable!())
    }
}

/// A checked token: its claims and its MAC (the server remembers used ones).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct VerifiedToken {
    pub claims: TokenClaims,
    pub mac: [u8; MAC_LEN],
}

/// Signs `claims` into a token's text.
pub fn issue(claims: &TokenClaims, secret: &TokenSecret) -> Result<String, TokenError> {
    if claims.name.len() > MAX_NAME || claims.name.chars().any(char::is_control) {
        return Err(TokenError::Invalid(format!(
            "the name must be at most {MAX_NAME} bytes with no control characters"
        )));
    }
    let mut bytes = vec![FORMAT];
    codec::encode_into(claims, &mut bytes, "token claims")
        .map_err(|e| TokenError::Invalid(e.to_string()))?;
    let mut mac = secret.mac();
    mac.update(&bytes);
    bytes.extend_from_slice(&mac.finalize().into_bytes());
    Ok(hex::encode(bytes))
}

/// Checks a token's text: signature first, then layout, then expiry at `now`
/// (unix seconds).
pub fn verify(text: &str, secret: &TokenSecret, now: u64) -> Result<VerifiedToken, TokenError> {
    if text.len() > MAX_TOKEN {
        return Err(TokenError::Malformed(format!(
            "{} characters, at most {MAX_TOKEN}",
            text.len()
        )));
    }
    let bytes = from_hex(text)?;
    if bytes.len() < 1 + MAC_LEN {
        return Err(TokenError::Malformed(format!("only {} bytes", bytes.len())));
    }
    let (signed, tag) = bytes.split_at(bytes.len() - MAC_LEN);
    let mut mac = secret.mac();
    mac.update(signed);
    mac.verify_slice(tag)
        .map_err(|_| TokenError::BadSignature)?;
    if signed[0] != FORMAT {
        return Err(TokenError::Malformed(format!(
            "format {} (this server reads {FORMAT})",
            signed[0]
        )));
    }
    let claims: TokenClaims = codec::decode(&signed[1..], MAX_TOKEN, "token claims")
        .map_err(|e| TokenError::Malformed(e.to_string()))?;
    if now > claims.expires {
        return Err(TokenError::Expired {
            expires: claims.expires,
            now,
        });
    }
    let mut kept = [0u8; MAC_LEN];
    kept.copy_from_slice(tag);
    Ok(VerifiedToken { claims, mac: kept })
}

fn from_hex(text: &str) -> Result<Vec<u8>, TokenError> {
    hex::decode(text.trim()).map_err(|e| TokenError::Malformed(fingerprint::hex_error(&e)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn secret(byte: u8) -> TokenSecret {
        TokenSecret::new(vec![byte; 32]).expect("32 bytes")
    }

    fn claims() -> TokenClaims {
        TokenClaims {
            client_id: 42,
            name: "ada".into(),
            expires: 1_000,
            nonce: [7; 16],
        }
    }

    #[test]
    fn a_token_verifies_until_it_expires() {
        let token = issue(&claims(), &secret(1)).expect("issue");
        let verified = verify(&token, &secret(1), 1_000).expect("valid at expiry");
        assert_eq!(verified.claims, claims());
        assert_eq!(
            verify(&token, &secret(1), 1_001),
            Err(TokenError::Expired {
                expires: 1_000,
                now: 1_001
            })
        );
        assert!(token.len() <= MAX_TOKEN);
    }

    #[test]
    fn another_secret_or_any_changed_digit_is_a_bad_signature() {
        let token = issue(&claims(), &secret(1)).expect("issue");
        assert_eq!(verify(&token, &secret(2), 0), Err(TokenError::BadSignature));
        for i in 0..token.len() {
            let mut bytes = token.clone().into_bytes();
            bytes[i] = if bytes[i] == b'0' { b'1' } else { b'0' };
            let changed = String::from_utf8(bytes).expect("ascii");
            assert_eq!(
                verify(&changed, &secret(1), 0),
                Err(TokenError::BadSignature),
                "digit {i}"
            );
        }
    }

    #[test]
    fn garbage_and_short_secrets_are_refused() {
        for text in ["", "zz", "abc", "00", &"ab".repeat(600)] {
            assert!(
                matches!(verify(text, &secret(1), 0), Err(TokenError::Malformed(_))),
                "{text}"
            );
        }
        assert_eq!(
            TokenSecret::new(vec![0; 31]).map(drop),
            Err(TokenError::ShortSecret { len: 31 })
        );
        let long_name = TokenClaims {
            name: "x".repeat(MAX_NAME + 1),
            ..claims()
        };
        assert!(issue(&long_name, &secret(1)).is_err());
    }
}
