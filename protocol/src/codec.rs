//! bincode 2 (serde mode) with a decode limit, and the protocol's error type.

use serde::Serialize;
use serde::de::DeserializeOwned;
use thiserror::Error;

/// Everything that can be wrong with bytes from a peer.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ProtocolError {
    #[error("message of {size} bytes exceeds the limit of {limit}")]
    TooLarge { size: usize, limit: usize },
    #[error("malformed {what}: {reason}")]
    Malformed { what: &'static str, reason: String },
    #[error("{what} has {extra} trailing bytes")]
    Trailing { what: &'static str, extra: usize },
    #[error("protocol version {got} is not supported (this side speaks {supported})")]
    Version { got: u32, supported: u32 },
    #[error("invalid {what}: {reason}")]
    Invalid { what: &'static str, reason: String },
}

fn config() -> bincode::config::Configuration<
    bincode::config::LittleEndian,
    bincode::config::Varint,
    bincode::config::Limit<{ crate::MAX_CONTROL_FRAME }>,
> {
    bincode::config::standard().with_limit::<{ crate::MAX_CONTROL_FRAME }>()
}

/// Messages up to this size are encoded on the stack first and copied out
/// once: inputs, pings and acks are tens of bytes, and encoding them into a
/// growing `Vec` reallocated it about six times each.
const SMALL_MESSAGE: usize = 512;

/// What an encoding failure of `what` says.
fn encode_error(what: &'static str, e: bincode::error::EncodeError) -> ProtocolError {
    ProtocolError::Malformed {
        what,
        reason: e.to_string(),
    }
}

/// Encodes `value`.
pub fn encode<T: Serialize>(value: &T, what: &'static str) -> Result<Vec<u8>, ProtocolError> {
    let mut small = [0u8; SMALL_MESSAGE];
    match bincode::serde::encode_into_slice(value, &mut small, config()) {
        Ok(length) => Ok(small[..length].to_vec()),
        // Larger than the stack buffer: into a growing `Vec` after all.
        Err(bincode::error::EncodeError::UnexpectedEnd) => {
            bincode::serde::encode_to_vec(value, config()).map_err(|e| encode_error(what, e))
        }
        Err(e) => Err(encode_error(what, e)),
    }
}

/// Appends the encoding of `value` to `out`, in place (no buffer of its own:
/// a snapshot part's payload goes straight after its index).
pub fn encode_into<T: Serialize>(
    value: &T,
    out: &mut Vec<u8>,
    what: &'static str,
) -> Result<(), ProtocolError> {
    bincode::serde::encode_into_std_write(value, out, config())
        .map(|_| ())
        .map_err(|e| encode_error(what, e))
}

/// Encodes `value` into `buffer` without allocating; returns the bytes written.
pub fn encode_into_slice<T: Serialize>(
    value: &T,
    buffer: &mut [u8],
    what: &'static str,
) -> Result<usize, ProtocolError> {
    bincode::serde::encode_into_slice(value, buffer, config()).map_err(|e| encode_error(what, e))
}

/// Decodes one `T` that must fill `bytes` exactly, refusing input over `limit`.
pub fn decode<T: DeserializeOwned>(
    bytes: &[u8],
    limit: usize,
    what: &'static str,
) -> Result<T, ProtocolError> {
    let (value, used) = decode_prefix(bytes, limit, what)?;
    if used != bytes.len() {
        return Err(ProtocolError::Trailing {
            what,
            extra: bytes.len() - used,
        });
    }
    Ok(value)
}

/// Decodes one `T` from the start of `bytes`; returns it and the bytes used.
pub fn decode_prefix<T: DeserializeOwned>(
    bytes: &[u8],
    limit: usize,
    what: &'static str,
) -> Result<(T, usize), ProtocolError> {
    if bytes.len() > limit {
        return Err(ProtocolError::TooLarge {
            size: bytes.len(),
            limit,
        });
    }
    // The configured limit bounds every allocation a length prefix can ask for.
    bincode::serde::decode_from_slice(bytes, config()).map_err(|e| ProtocolError::Malformed {
        what,
        reason: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_and_large_messages_encode_as_bincode_does() {
        for length in [
            0usize,
            10,
            SMALL_MESSAGE - 8,
            SMALL_MESSAGE,
            4 * SMALL_MESSAGE,
        ] {
            let value: Vec<u8> = (0..length).map(|i| (i * 7) as u8).collect();
            let expected = bincode::serde::encode_to_vec(&value, config()).expect("encodes");
            assert_eq!(
                encode(&value, "test").expect("encodes"),
                expected,
                "{length}"
            );
            let mut appended = vec![7u8];
            encode_into(&value, &mut appended, "test").expect("encodes");
            assert_eq!(appended[1..], expected[..], "{length}");
        }
    }
}
