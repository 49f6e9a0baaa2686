//! The serial firmware around a blob: built with `MICROVALUE_BLOB` set (in
//! a target folder per blob, so each blob builds once), started in qemu
//! with UART0 on stdio.
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::{bail, Context};

use super::link::QemuTransport;

/// The firmware crate's folder (`runtime/firmware` of this repository).
pub fn firmware_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../runtime/firmware")
}

/// The qemu that runs the firmware: `MICROVALUE_QEMU` if set (a qemu outside the path),
/// else `qemu-system-arm` from the path.
pub fn qemu_program() -> String {
    std::env::var("MICROVALUE_QEMU").unwrap_or_else(|_| "qemu-system-arm".to_owned())
}

/// What building and running the firmware needs, the target installed and qemu
/// ([`qemu_program`]): an error that says how to install them, so that a long run fails at
/// its start rather than at its first firmware. rustc runs in the firmware's folder, where
/// cargo builds it, so that a toolchain override there is the one checked.
pub fn check_toolchain() -> anyhow::Result<()> {
    const HINT: &str = "bash runtime/firmware/install-toolchain.sh installs it";
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".to_owned());
    let libdir = Command::new(rustc)
        .current_dir(firmware_dir())
        .args([
            "--print",
            "target-libdir",
            "--target",
            "thumbv7em-none-eabihf",
        ])
        .output()
        .context("cannot run rustc to find the thumbv7em-none-eabihf target")?;
    if !libdir.status.success() {
        bail!(
            "rustc cannot find the thumbv7em-none-eabihf target ({HINT}): {}",
            String::from_utf8_lossy(&libdir.stderr).trim()
        );
    }
    let libdir = PathBuf::from(String::from_utf8_lossy(&libdir.stdout).trim());
    if !libdir.is_dir() {
        bail!("the Rust target thumbv7em-none-eabihf is not installed ({HINT})");
    }
    let qemu = qemu_program();
    let runs = Command::new(&qemu)
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
    if !runs.is_ok_and(|status| status.success()) {
        bail!("cannot run {qemu} ({HINT}, or set MICROVALUE_QEMU to a qemu-system-arm)");
    }
    Ok(())
}

/// The largest blob the serial firmware embeds: the board's 4 MiB of flash
/// (`runtime/firmware/memory.x`) less 256 KiB for the firmware's own code and data, which
/// take a fraction of that (`docs/measurements/firmware.md`).
pub const FIRMWARE_MAX_BLOB: usize = (4 << 20) - (256 << 10);

/// Builds the serial firmware embedding `blob`; returns the ELF's path.
/// Needs cargo and the `thumbv7em-none-eabihf` target
/// (`runtime/firmware/install-toolchain.sh` installs it).
pub fn build_serial_firmware(blob: &Path) -> anyhow::Result<PathBuf> {
    let bytes = crate::commands::read_blob(blob)?;
    if bytes.len() > FIRMWARE_MAX_BLOB {
        bail!(
            "{}: blob is {} bytes, the firmware holds at most {FIRMWARE_MAX_BLOB}",
            blob.display(),
            bytes.len()
        );
    }
    // The firmware would refuse a bad blob only after a build and a boot: refuse it here, with
    // the runtime's own error.
    microvalue_runtime::Model::from_bytes(&bytes)
        .map_err(|e| anyhow::anyhow!("{}: not a valid model blob: {e}", blob.display()))?;
    let blob = blob
        .canonicalize()
        .with_context(|| format!("cannot resolve {}", blob.display()))?;
    let dir = firmware_dir();
    let target = dir.join(format!(
        "target/pil-{:08x}",
        microvalue_runtime::crc32(&bytes)
    ));
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
    let status = crate::child::dies_with_parent(&mut Command::new(cargo))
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
            "building the serial firmware failed ({status}); if the thumbv7em-none-eabihf \
             target is missing, bash runtime/firmware/install-toolchain.sh installs it"
        );
    }
    Ok(target.join("thumbv7em-none-eabihf/release/serial"))
}

/// Starts `elf` on qemu's mps2-an386 (Cortex-M4) with UART0 on stdio and
/// `-icount shift=0`, so SysTick counts instructions.
pub fn start_qemu(elf: &Path) -> anyhow::Result<QemuTransport> {
    let child = crate::child::dies_with_parent(&mut Command::new(qemu_program()))
        .args(["-machine", "mps2-an386", "-cpu", "cortex-m4"])
        .args(["-display", "none", "-monitor", "none", "-serial", "stdio"])
        .args(["-semihosting-config", "enable=on,target=native"])
        .args(["-icount", "shift=0", "-kernel"])
        .arg(elf)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .with_context(|| {
            format!(
                "cannot start {} (Debian: apt-get install qemu-system-arm)",
                qemu_program()
            )
        })?;
    Ok(QemuTransport::new(child)?)
}
