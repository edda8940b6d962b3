//! Any bytes as a state file, twice: as they are (the magic and the SHA-256
//! checked first), and as the body of a file whose checksum is right, so
//! that the fuzzer reaches the decoder and the resume behind the checksum.
//! Each is refused with an error or decodes to a state whose encoding
//! decodes and encodes to the same bytes again; a decoded state is resumed into a server on a small
//! scene, which takes it or refuses it, never panics.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use quiver_scene::Scene;
use quiver_server::cli::state_file::{self, MAGIC};
use quiver_server::core::{ServerConfig, ServerCore};
use sha2::{Digest, Sha256};

const SCENE: &str = r#"
[[particle]]
position = [0.0, 1.0, 0.0]
mass = 1.0

[[particle]]
position = [0.0, 2.0, 0.0]
mass = 1.0

[[constraint]]
kind = "distance"
particles = [0, 1]
"#;

fn check(bytes: &[u8]) {
    let path = Path::new("fuzzed.state");
    let Ok(state) = state_file::decode(bytes, path) else {
        return;
    };
    let encoded = state_file::encode(&state).expect("a decoded state encodes");
    let decoded = state_file::decode(&encoded, path).expect("an encoded state decodes");
    let again = state_file::encode(&decoded).expect("a decoded state encodes");
    assert_eq!(again, encoded, "encoding is stable across a round trip");
    let scene = Scene::from_str(SCENE, "fuzz").expect("the scene parses");
    let world = scene.build().expect("the scene builds");
    let mut core = ServerCore::new(ServerConfig::default(), SCENE.to_string(), world)
        .expect("a valid server");
    if core.resume(&state).is_ok() {
        core.step_once();
    }
}

fuzz_target!(|bytes: &[u8]| {
    check(bytes);
    let mut file = MAGIC.to_vec();
    file.extend_from_slice(&Sha256::digest(bytes));
    file.extend_from_slice(bytes);
    check(&file);
});
