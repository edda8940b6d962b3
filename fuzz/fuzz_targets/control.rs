//! Any bytes as a control stream, split where the input says: the frame
//! decoder hands back frames or an error, each frame decodes to a message or
//! an error, a connect token in a `Hello` is refused or verified; never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use quiver_protocol::control::{self, ClientControl};
use quiver_protocol::framing::FrameDecoder;
use quiver_protocol::token::{self, TokenSecret};

/// Small, so that the fuzzer reaches whole frames.
const LIMIT: usize = 64 * 1024;

fuzz_target!(|bytes: &[u8]| {
    let Some((&split, stream)) = bytes.split_first() else {
        return;
    };
    let chunk = usize::from(split).max(1);
    let mut decoder = FrameDecoder::new(LIMIT);
    let secret = TokenSecret::new(vec![7; 32]).expect("32 bytes");
    for piece in stream.chunks(chunk) {
        decoder.push(piece);
        loop {
            match decoder.next_frame() {
                Ok(Some(frame)) => {
                    assert!(frame.len() <= LIMIT);
                    if let Ok(ClientControl::Hello {
                        token: Some(text), ..
                    }) = control::decode_client(&frame)
                    {
                        let _ = token::verify(&text, &secret, 0);
                    }
                    let _ = control::decode_server(&frame);
                }
                Ok(None) => break,
                Err(_) => return,
            }
        }
    }
});
