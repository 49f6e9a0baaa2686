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

/// Builds the serial firmware embedding `blob`; returns the ELF's path.
/// Needs cargo and the `thumbv7em-none-eabihf` target (tests/run-all.sh
/// installs it).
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
        bail!("building the serial firmware failed ({status})");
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
