//! Any bytes as a datagram from either side: an error or a message, never a
//! panic; a decoded input's movement is finite once sanitised, and its
//! encoding decodes and re-encodes to the same bytes (bytes, not values: a
//! NaN movement is not equal to itself).
#![no_main]

use libfuzzer_sys::fuzz_target;
use quiver_protocol::datagram::{self, ClientDatagram};

fuzz_target!(|bytes: &[u8]| {
    if let Ok(message) = datagram::decode_client(bytes) {
        let ClientDatagram::Input { inputs, .. } = &message;
        for input in inputs {
            assert!(input.sanitized_movement().is_finite());
            assert!(input.sanitized_movement().length() <= 1.0 + 1e-9);
        }
        let again = datagram::encode_client(&message).expect("a decoded message encodes");
        let decoded = datagram::decode_client(&again).expect("our encoding decodes");
        let third = datagram::encode_client(&decoded).expect("encodes");
        assert_eq!(third, again);
    }
    let _ = datagram::decode_server(bytes);
});
