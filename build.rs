//! Finds Debian's Embree 3 (libembree-dev) and links it. Without it, radiant builds with the
//! pure-Rust BVH only, unless RADIANT_REQUIRE_EMBREE=1 (CI sets it), which makes a missing
//! Embree an error.
//!
//! The FFI is not generated here: src/accel/embree/sys.rs was generated once from the
//! installed headers by the command written at its top, and is committed. This build checks
//! that the installed header is the version those bindings were made from.

use std::path::{Path, PathBuf};

const BINDINGS_VERSION: &str = "31305"; // RTC_VERSION of Embree 3.13.5
const INSTALL: &str = "apt-get install libembree-dev";

fn main() {
    println!("cargo:rustc-check-cfg=cfg(has_embree)");
    println!("cargo:rerun-if-env-changed=RADIANT_REQUIRE_EMBREE");
    println!("cargo:rerun-if-env-changed=RADIANT_NO_EMBREE");
    println!("cargo:rerun-if-env-changed=EMBREE_DIR");
    let require = std::env::var("RADIANT_REQUIRE_EMBREE").is_ok_and(|v| v == "1");
    let disabled = std::env::var("RADIANT_NO_EMBREE").is_ok_and(|v| v == "1");

    let found = if disabled { Err("disabled by RADIANT_NO_EMBREE=1".to_string()) } else { find_embree() };
    match found {
        Ok(lib_dir) => {
            println!("cargo:rustc-link-search=native={}", lib_dir.display());
            println!("cargo:rustc-link-lib=dylib=embree3");
            println!("cargo:rustc-cfg=has_embree");
        }
        Err(why) => {
            let msg = format!("Embree 3 not found ({why}); building with the pure-Rust BVH only. `{INSTALL}` adds it.");
            if require {
                panic!("RADIANT_REQUIRE_EMBREE=1: {msg}");
            }
            println!("cargo:warning={msg}");
        }
    }
}

/// The folder holding libembree3.so, with a header matching the committed bindings.
fn find_embree() -> Result<PathBuf, String> {
    let (include, libs): (PathBuf, Vec<PathBuf>) = match std::env::var_os("EMBREE_DIR") {
        Some(d) => {
            let d = PathBuf::from(d);
            (d.join("include"), vec![d.join("lib"), d.join("lib64")])
        }
        None => (
            PathBuf::from("/usr/include"),
            ["/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib64", "/usr/lib", "/usr/local/lib"]
                .iter()
                .map(PathBuf::from)
                .collect(),
        ),
    };
    let config = include.join("embree3/rtcore_config.h");
    println!("cargo:rerun-if-changed={}", config.display());
    let text = std::fs::read_to_string(&config).map_err(|_| format!("no header {}", config.display()))?;
    let version = text
        .lines()
        .find_map(|l| l.strip_prefix("#define RTC_VERSION ").map(|v| v.trim().to_string()))
        .ok_or_else(|| format!("{}: no RTC_VERSION", config.display()))?;
    // Any 3.13.x shares the ABI of the bindings; other versions need them regenerated.
    if version.get(..3) != BINDINGS_VERSION.get(..3) {
        return Err(format!("{} is Embree {version}; the bindings are for {BINDINGS_VERSION}", config.display()));
    }
    libs.iter()
        .find(|d| Path::new(d).join("libembree3.so").exists())
        .cloned()
        .ok_or_else(|| "no libembree3.so in the standard library folders (set EMBREE_DIR)".to_string())
}
