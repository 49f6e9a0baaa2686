//! The serial firmware around a blob: built with `MICROVALUE_BLOB` set (in
//! a target folder per blob, so each blob builds once), started in qemu
//! with UART0 on stdio.
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::{bail, Context};

use super::link::QemuTransport;

/// The firmware crate's folder (`runtime/firmware` of this repository).
pub fn firmware_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../runtime/firmware")
}

/// What building and running the firmware needs, the target installed and qemu on the
/// path: an error that says how to install them, so that a long run fails at its start
/// rather than at its first firmware.
pub fn check_toolchain() -> anyhow::Result<()> {
    const HINT: &str = "bash runtime/firmware/install-toolchain.sh installs it";
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".to_owned());
    let libdir = Command::new(rustc)
        .args([
            "--print",
            "target-libdir",
            "--target",
            "thumbv7em-none-eabihf",
        ])
        .output()
        .context("cannot run rustc to find the thumbv7em-none-eabihf target")?;
    let libdir = PathBuf::from(String::from_utf8_lossy(&libdir.stdout).trim());
    if !libdir.is_dir() {
        bail!("the Rust target thumbv7em-none-eabihf is not installed ({HINT})");
    }
    let qemu = Command::new("qemu-system-arm")
        .arg("--version")
        .stdout(Stdio::null())
        .status();
    if !qemu.is_ok_and(|status| status.success()) {
        bail!("qemu-system-arm is not on the path ({HINT})");
    }
    Ok(())
}

/// Builds the serial firmware embedding `blob`; returns the ELF's path.
/// Needs cargo and the `thumbv7em-none-eabihf` target
/// (`runtime/firmware/install-toolchain.sh` installs it).
pub fn build_serial_firmware(blob: &Path) -> anyhow::Result<PathBuf> {
    let bytes =
        std::fs::read(blob).with_context(|| format!("cannot read blob {}", blob.display()))?;
    let blob = blob
        .canonicalize()
        .with_context(|| format!("cannot resolve {}", blob.display()))?;
    let dir = firmware_dir();
    let target = dir.join(format!(
        "target/pil-{:08x}",
        microvalue_runtime::crc32(&bytes)
    ));
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
    let status = Command::new(cargo)
        .current_dir(&dir)
        .args(["build", "--release", "--bin", "serial"])
        .args(["--target", "thumbv7em-none-eabihf", "--target-dir"])
        .arg(&target)
        .env("MICROVALUE_BLOB", &blob)
        .env_remove("CARGO_TARGET_DIR")
        .status()
        .context("cannot start cargo to build the firmware")?;
    if !status.success() {
        bail!(
            "building the serial firmware failed ({status}); it needs the thumbv7em-none-eabihf \
             target and qemu-system-arm: bash runtime/firmware/install-toolchain.sh"
        );
    }
    Ok(target.join("thumbv7em-none-eabihf/release/serial"))
}

/// Starts `elf` on qemu's mps2-an386 (Cortex-M4) with UART0 on stdio and
/// `-icount shift=0`, so SysTick counts instructions (shared/PLATFORM.md).
pub fn start_qemu(elf: &Path) -> anyhow::Result<QemuTransport> {
    let child = Command::new("qemu-system-arm")
        .args(["-machine", "mps2-an386", "-cpu", "cortex-m4"])
        .args(["-display", "none", "-monitor", "none", "-serial", "stdio"])
        .args(["-semihosting-config", "enable=on,target=native"])
        .args(["-icount", "shift=0", "-kernel"])
        .arg(elf)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .context("cannot start qemu-system-arm (Debian: apt-get install qemu-system-arm)")?;
    Ok(QemuTransport::new(child)?)
}
