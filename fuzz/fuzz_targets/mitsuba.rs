//! The Mitsuba XML reader on arbitrary text: a scene or an error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = radiant::scene::Scene::from_mitsuba_xml(text, "fuzz.xml", std::path::Path::new("/nonexistent-fuzz-dir"));
    }
});
