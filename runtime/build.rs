//! Sets `microvalue_arm_dsp` on targets whose cores all have the Armv7E-M DSP
//! extension (SXTB16, SMLAD): `thumbv7em-*`, the Cortex-M4 and M7. Stable Rust
//! does not expose `target_feature = "dsp"` to `cfg`, so the target name
//! decides; a nightly build with the feature enabled is honoured as well.
use std::env;

fn main() {
    println!("cargo::rustc-check-cfg=cfg(microvalue_arm_dsp)");
    println!("cargo::rerun-if-changed=build.rs");
    let target = env::var("TARGET").unwrap_or_default();
    let features = env::var("CARGO_CFG_TARGET_FEATURE").unwrap_or_default();
    let arm = env::var("CARGO_CFG_TARGET_ARCH").is_ok_and(|arch| arch == "arm");
    if arm && (target.starts_with("thumbv7em-") || features.split(',').any(|f| f == "dsp")) {
        println!("cargo::rustc-cfg=microvalue_arm_dsp");
    }
}
