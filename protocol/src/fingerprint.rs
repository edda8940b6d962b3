//! Certificate fingerprints: how a client pins exactly one server. The server
//! prints the SHA-256 of its certificate (DER) as hex; a client given that hex
//! accepts only the certificate with that digest.

use sha2::{Digest, Sha256};

use crate::codec::ProtocolError;

/// A SHA-256 digest of a certificate's DER bytes.
pub type Fingerprint = [u8; 32];

/// The SHA-256 digest of `der`.
pub fn of(der: &[u8]) -> Fingerprint {
    Sha256::digest(der).into()
}

/// Lower-case hex, 64 characters, no separators.
pub fn to_hex(fingerprint: &Fingerprint) -> String {
    hex::encode(fingerprint)
}

/// Parses 64 hex digits, either case; `:` and spaces between them are ignored
/// (so `AB:CD:...` as other tools print it works too).
pub fn parse(text: &str) -> Result<Fingerprint, ProtocolError> {
    let invalid = |reason: String| ProtocolError::Invalid {
        what: "certificate fingerprint",
        reason,
    };
    let digits: Vec<u8> = text
        .bytes()
        .filter(|b| *b != b':' && !b.is_ascii_whitespace())
        .collect();
    if digits.len() != 64 {
        return Err(invalid(format!(
            "expected 64 hex digits (SHA-256), got {}",
            digits.len()
        )));
    }
    let mut out = [0u8; 32];
    hex::decode_to_slice(&digits, &mut out).map_err(|e| invalid(hex_error(&e)))?;
    Ok(out)
}

/// A hex decoding error in the words of the protocol's other text errors
/// (fingerprints and connect tokens say them the same way).
pub(crate) fn hex_error(error: &hex::FromHexError) -> String {
    match error {
        hex::FromHexError::InvalidHexCharacter { c, .. } => format!("`{c}` is not a hex digit"),
        hex::FromHexError::OddLength => "odd number of hex digits".into(),
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_round_trips_in_any_spelling() {
        let f = of(b"a certificate");
        let hex = to_hex(&f);
        assert_eq!(hex.len(), 64);
        assert_eq!(parse(&hex), Ok(f));
        assert_eq!(parse(&hex.to_uppercase()), Ok(f));
        let colons: Vec<String> = hex
            .as_bytes()
            .chunks(2)
            .map(|c| String::from_utf8_lossy(c).into_owned())
            .collect();
        assert_eq!(parse(&colons.join(":")), Ok(f));
    }

    #[test]
    fn bad_text_is_refused() {
        assert!(parse("").is_err());
        assert!(parse(&"0".repeat(63)).is_err());
        assert!(parse(&"g".repeat(64)).is_err());
        assert!(parse(&"é".repeat(32)).is_err());
    }
}
