//! The TOML scene parser on arbitrary input: it must return a scene or an error, never panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        // Meshes are looked up relative to an empty folder, so no input reaches real files.
        let _ = radiant::scene::Scene::from_toml_in(text, "fuzz.toml", std::path::Path::new("/nonexistent-fuzz-dir"));
    }
});
