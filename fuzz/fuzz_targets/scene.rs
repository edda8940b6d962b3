//! Any text as a scene file: an error naming what is wrong, or a scene that
//! builds a world (or refuses to, with an error); never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use quiver_scene::Scene;

fuzz_target!(|bytes: &[u8]| {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    if let Ok(scene) = Scene::from_str(text, "fuzz.toml") {
        let _ = scene.build();
    }
});
