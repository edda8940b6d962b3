//! `quiver-server token`: a connect token signed with the server's secret,
//! for a player to present in `Hello`.

use std::path::PathBuf;
use std::time::Duration;

use quiver_protocol::token::{self, MAX_TTL_SECS, TokenClaims, TokenError, TokenSecret};

/// `quiver-server token`: sign a connect token.
#[derive(Clone, Debug, clap::Args)]
pub struct TokenArgs {
    /// The secret shared with the server (`--auth-secret-file`)
    #[arg(long, value_name = "FILE")]
    pub secret_file: PathBuf,
    /// The player's id; one session per id at a time
    #[arg(long, value_name = "N")]
    pub client_id: u64,
    /// How long the token stays valid (`300`, `5m`, `1h`; whole seconds, at
    /// most one day)
    #[arg(long, value_name = "DURATION", default_value = "300", value_parser = quiver_flags::duration)]
    pub ttl: Duration,
    /// The name the player must join with [default: any]
    #[arg(long, value_name = "NAME", default_value = "")]
    pub name: String,
}

/// The token `args` ask for, issued at `now` (unix seconds) with `nonce`.
pub fn issue_token(
    args: &TokenArgs,
    secret: &TokenSecret,
    now: u64,
    nonce: [u8; 16],
) -> Result<String, TokenError> {
    let ttl = args.ttl;
    if ttl.subsec_nanos() != 0 || !(1..=MAX_TTL_SECS).contains(&ttl.as_secs()) {
        return Err(TokenError::Invalid(format!(
            "--ttl {} is not in 1..={MAX_TTL_SECS} whole seconds",
            ttl.as_secs_f64()
        )));
    }
    let claims = TokenClaims {
        client_id: args.client_id,
        name: args.name.clone(),
        expires: now.saturating_add(ttl.as_secs()),
        nonce,
    };
    token::issue(&claims, secret)
}
