//! The PLY import on arbitrary bytes (ASCII or binary): a scene or an error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = radiant::scene::ply_from_bytes(data);
});
