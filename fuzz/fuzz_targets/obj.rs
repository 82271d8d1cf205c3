//! The OBJ/MTL import on arbitrary OBJ text: a scene or an error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = radiant::scene::obj_from_bytes(data);
});
