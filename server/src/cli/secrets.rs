//! The secrets `serve` reads from files: the connect-token secret
//! (`--auth-secret-file`, also read by `token`) and the admin token
//! (`--admin-token-file`). Each refusal names the file and why.

use std::path::{Path, PathBuf};

use quiver_protocol::token::TokenSecret;

/// A secret or admin-token file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SecretFileError {
    #[error("cannot read {}: {source}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: {reason}", path.display())]
    Invalid { path: PathBuf, reason: String },
}

/// The token secret in `path`: its bytes as they are (e.g. `head -c 32
/// /dev/urandom > secret`), at least 32 of them.
pub fn load_secret(path: &Path) -> Result<TokenSecret, SecretFileError> {
    let bytes = std::fs::read(path).map_err(|source| SecretFileError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    TokenSecret::new(bytes).map_err(|e| SecretFileError::Invalid {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

/// Shortest admin token accepted (bytes, after trimming the line end).
pub const MIN_ADMIN_TOKEN: usize = 16;

/// The admin token in `path`: its text without surrounding whitespace.
pub fn load_admin_token(path: &Path) -> Result<String, SecretFileError> {
    let text = std::fs::read_to_string(path).map_err(|source| SecretFileError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let token = text.trim();
    if token.len() < MIN_ADMIN_TOKEN {
        return Err(SecretFileError::Invalid {
            path: path.to_path_buf(),
            reason: format!(
                "the admin token is {} bytes; at least {MIN_ADMIN_TOKEN} are needed",
                token.len()
            ),
        });
    }
    Ok(token.to_string())
}
