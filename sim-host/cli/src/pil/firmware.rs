//! The serial firmware and the qemu it runs on: built once, since it reads its blob from a
//! flash region of its own (`BLOB` in `runtime/firmware/memory.x`) rather than embedding it,
//! and started per blob with qemu's generic loader putting the blob in that region and UART0
//! on stdio.
use std::io::Read as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use microvalue_runtime::wire::DELIMITER;

use super::link::{QemuTransport, Transport as _};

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

/// The first address of the serial firmware's blob region (`ORIGIN(BLOB)` in
/// `runtime/firmware/memory.x`): the top MiB of mps2-an386's 4 MiB of code memory, below which
/// the firmware's own code and data take a fraction of the rest
/// (`docs/measurements/firmware.md`).
pub const BLOB_REGION_START: u32 = 0x0030_0000;

/// The bytes of the blob region (`LENGTH(BLOB)` in `runtime/firmware/memory.x`): the largest
/// blob the serial firmware serves.
pub const BLOB_REGION_LEN: u64 = 1 << 20;

/// How long the firmware may take from qemu's start to its ready delimiter: its boot checks
/// the whole blob (CRC-32, every op), at most tens of millions of instructions, under a second
/// in qemu, so this only bounds a firmware that hangs.
const STARTUP_TIMEOUT: Duration = Duration::from_secs(20);

/// Why the serial firmware is not serving a blob. Every message carries its cause, so no
/// variant also names it as its `source` (an error chain would print it twice).
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The blob file cannot be read.
    #[error("firmware could not load {}: {error}", blob.display())]
    Unreadable {
        /// The blob file.
        blob: PathBuf,
        /// Why not.
        error: std::io::Error,
    },
    /// The blob is larger than the firmware's blob region.
    #[error(
        "firmware could not load {}: {bytes} bytes, more than its {BLOB_REGION_LEN}-byte blob \
         region (runtime/firmware/memory.x)",
        blob.display()
    )]
    TooLarge {
        /// The blob file.
        blob: PathBuf,
        /// Its size.
        bytes: u64,
    },
    /// The runtime on the host refuses the blob ([`check_blob`]).
    #[error("firmware could not load {}: not a valid model blob: {error}", blob.display())]
    Invalid {
        /// The blob file.
        blob: PathBuf,
        /// The runtime's reason.
        error: microvalue_runtime::Error,
    },
    /// qemu's option syntax cannot carry the path.
    #[error("firmware could not load {}: qemu's -device option needs a UTF-8 path", blob.display())]
    NonUtf8Path {
        /// The blob file.
        blob: PathBuf,
    },
    /// qemu does not start.
    #[error("cannot start {qemu} (Debian: apt-get install qemu-system-arm): {error}")]
    Spawn {
        /// The qemu program ([`qemu_program`]).
        qemu: String,
        /// Why it does not start.
        error: std::io::Error,
    },
    /// qemu exited before the firmware was ready: the firmware refused the blob at boot (it
    /// prints why) or qemu could not load the file (qemu prints why).
    #[error("firmware could not load {}: {said}", blob.display())]
    Refused {
        /// The blob file.
        blob: PathBuf,
        /// What qemu and the firmware printed on stderr.
        said: String,
    },
    /// The firmware sent something other than its ready delimiter first, or nothing in time.
    #[error(
        "firmware did not report ready with {} ({what}); is the ELF the serial firmware?",
        blob.display()
    )]
    NotReady {
        /// The blob file.
        blob: PathBuf,
        /// What came instead.
        what: String,
    },
}

/// Builds the serial firmware (every blob runs on the same build, in
/// `runtime/firmware/target/pil`); returns the ELF's path. Needs cargo and the
/// `thumbv7em-none-eabihf` target (`runtime/firmware/install-toolchain.sh` installs it).
pub fn build_serial_firmware() -> anyhow::Result<PathBuf> {
    let dir = firmware_dir();
    let target = dir.join("target/pil");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
    let status = crate::child::dies_with_parent(&mut Command::new(cargo))
        .current_dir(&dir)
        .args(["build", "--release", "--bin", "serial"])
        .args(["--target", "thumbv7em-none-eabihf", "--target-dir"])
        .arg(&target)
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

/// Refuses `blob` when it does not fit the blob region: qemu's loader would write past it.
fn fits_region(blob: &Path) -> Result<(), StartError> {
    let bytes = std::fs::metadata(blob)
        .map_err(|error| StartError::Unreadable {
            blob: blob.to_path_buf(),
            error,
        })?
        .len();
    if bytes > BLOB_REGION_LEN {
        return Err(StartError::TooLarge {
            blob: blob.to_path_buf(),
            bytes,
        });
    }
    Ok(())
}

/// Checks `blob` on the host as the firmware checks it at boot (it fits the blob region and
/// the runtime loads it), so that a bad blob fails with the runtime's error before a firmware
/// build and a qemu start.
pub fn check_blob(blob: &Path) -> Result<(), StartError> {
    fits_region(blob)?;
    let bytes = std::fs::read(blob).map_err(|error| StartError::Unreadable {
        blob: blob.to_path_buf(),
        error,
    })?;
    microvalue_runtime::Model::from_bytes(&bytes).map_err(|error| StartError::Invalid {
        blob: blob.to_path_buf(),
        error,
    })?;
    Ok(())
}

/// Starts the serial firmware `elf` on qemu's mps2-an386 (Cortex-M4) with `blob` in its blob
/// region, UART0 on stdio and `-icount shift=0` (so SysTick counts instructions), and returns
/// the link once the firmware has validated the blob and sent its ready delimiter. A blob it
/// refuses is an error naming the blob, with the firmware's reason.
pub fn start_serial(elf: &Path, blob: &Path) -> Result<QemuTransport, StartError> {
    let owned = || blob.to_path_buf();
    fits_region(blob)?;
    let file = blob
        .to_str()
        .ok_or_else(|| StartError::NonUtf8Path { blob: owned() })?;
    // qemu splits options at commas; a doubled comma is a literal one.
    let loader = format!(
        "loader,file={},addr={BLOB_REGION_START:#x},force-raw=on",
        file.replace(',', ",,")
    );
    let spawn_error = |error| StartError::Spawn {
        qemu: qemu_program(),
        error,
    };
    let mut child = crate::child::dies_with_parent(&mut Command::new(qemu_program()))
        .args(["-machine", "mps2-an386", "-cpu", "cortex-m4"])
        .args(["-display", "none", "-monitor", "none", "-serial", "stdio"])
        .args(["-semihosting-config", "enable=on,target=native"])
        .args(["-icount", "shift=0", "-kernel"])
        .arg(elf)
        // force-raw: the blob's bytes as they are, never parsed as an ELF or image file.
        .args(["-device", &loader])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(spawn_error)?;
    // Drained for as long as qemu runs, so that it never blocks on a full pipe; read only
    // when qemu exits before the firmware is ready.
    let stderr = child.stderr.take().map(|mut pipe| {
        std::thread::spawn(move || {
            let mut said = Vec::new();
            let _ = (&mut pipe).take(64 << 10).read_to_end(&mut said);
            let _ = std::io::copy(&mut pipe, &mut std::io::sink());
            String::from_utf8_lossy(&said).into_owned()
        })
    });
    let mut transport = QemuTransport::new(child).map_err(spawn_error)?;
    match transport.receive(Instant::now() + STARTUP_TIMEOUT) {
        Ok(Some(DELIMITER)) => Ok(transport),
        Ok(Some(byte)) => Err(StartError::NotReady {
            blob: owned(),
            what: format!("byte {byte:#04x} first"),
        }),
        Ok(None) => Err(StartError::NotReady {
            blob: owned(),
            what: format!("nothing in {STARTUP_TIMEOUT:?}"),
        }),
        Err(_closed) => {
            // qemu has exited: dropping the transport reaps it, and its stderr ends.
            drop(transport);
            let said = stderr
                .and_then(|reader| reader.join().ok())
                .unwrap_or_default();
            let said = said.trim();
            Err(StartError::Refused {
                blob: owned(),
                said: if said.is_empty() {
                    "qemu exited before the firmware was ready, printing nothing".to_owned()
                } else {
                    said.replace('\n', "; ")
                },
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_blob_region_is_the_one_memory_x_reserves() {
        let memory = std::fs::read_to_string(firmware_dir().join("memory.x")).unwrap();
        let line = format!(
            "BLOB  : ORIGIN = {BLOB_REGION_START:#010x}, LENGTH = {}M",
            BLOB_REGION_LEN >> 20
        );
        assert!(memory.contains(&line), "memory.x has no line {line:?}");
    }
}
