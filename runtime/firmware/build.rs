//! Puts `memory.x` on the linker's search path and links with cortex-m-rt's
//! `link.x`, whatever directory cargo is started from; copies the blob the
//! serial controller embeds: `$MICROVALUE_BLOB` (a path, relative to this
//! folder or absolute), by default the mixed golden blob.
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::copy("memory.x", out.join("memory.x")).expect("memory.x is beside build.rs");
    let blob = env::var_os("MICROVALUE_BLOB")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("golden/mixed.mvb"));
    if let Err(error) = fs::copy(&blob, out.join("controller.mvb")) {
        panic!("cannot read MICROVALUE_BLOB {}: {error}", blob.display());
    }
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rustc-link-arg-bins=-Tlink.x");
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=golden");
    println!("cargo:rerun-if-env-changed=MICROVALUE_BLOB");
    println!("cargo:rerun-if-changed={}", blob.display());
}
