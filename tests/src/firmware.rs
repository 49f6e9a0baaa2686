//! The firmware check: the golden blobs, what the host runtime computes on
//! them, and building and running the firmware in qemu.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use microvalue_export::golden::{bench_model, mixed_model, GoldenModel, BENCH_SHAPES};
use microvalue_runtime::Model;

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// The firmware crate's folder.
pub fn firmware_dir() -> PathBuf {
    repo_root().join("runtime/firmware")
}

/// A golden model with the names of its files in `runtime/firmware/golden/`.
pub struct GoldenSet {
    /// The tag the firmware prints (`mixed`, `bench128x128`, ...).
    pub tag: String,
    /// The blob and its inputs.
    pub model: GoldenModel,
}

impl GoldenSet {
    /// Path of the blob file.
    pub fn blob_path(&self) -> PathBuf {
        firmware_dir().join(format!("golden/{}.mvb", self.tag))
    }

    /// Path of the inputs file (f32, little-endian).
    pub fn inputs_path(&self) -> PathBuf {
        firmware_dir().join(format!("golden/{}-inputs.f32", self.tag))
    }

    /// The inputs file's bytes.
    pub fn inputs_bytes(&self) -> Vec<u8> {
        self.model
            .inputs
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect()
    }
}

/// The golden sets the firmware embeds, in its order: the mixed blob, then
/// one bench blob per shape (`bench<in>x<out>`).
pub fn golden_sets() -> Vec<GoldenSet> {
    let mixed = GoldenSet {
        tag: "mixed".to_owned(),
        model: mixed_model().expect("the mixed golden model builds"),
    };
    let benches = BENCH_SHAPES.iter().map(|&(n_in, n_out)| GoldenSet {
        tag: format!("bench{n_in}x{n_out}"),
        model: bench_model(n_in, n_out).expect("the bench golden models build"),
    });
    std::iter::once(mixed).chain(benches).collect()
}

/// The `output` lines the firmware must print for `set`, computed by the
/// host runtime in the same order: one executor per network, kept across
/// cases.
pub fn host_output_lines(set: &GoldenSet) -> Result<Vec<String>, microvalue_runtime::Error> {
    let model = Model::from_bytes(&set.model.blob)?;
    let mut scratch = vec![0u8; model.scratch_len()];
    let mut inputs = set.model.inputs.iter().copied();
    let mut lines = Vec::new();
    for network in model.networks() {
        let mut executor = network.executor(&mut scratch)?;
        for case in 0..set.model.cases {
            for port in 0..network.input_count() {
                let values: Vec<f32> = inputs.by_ref().take(network.input_len(port)?).collect();
                executor.set_input(port, &values)?;
            }
            executor.run()?;
            for port in 0..network.output_count() {
                let hex: String = executor
                    .output_bytes(port)?
                    .iter()
                    .map(|b| format!("{b:02x}"))
                    .collect();
                lines.push(format!(
                    "output {} {} {case} {port} {hex}",
                    set.tag,
                    network.name()
                ));
            }
        }
    }
    Ok(lines)
}

/// Builds the firmware (release) in its own target folder; returns the ELF.
pub fn build_firmware() -> Result<PathBuf, String> {
    build_firmware_in("target", &[])
}

/// Builds the firmware that panics at start-up (feature `deliberate-panic`),
/// in a target folder of its own so that it never replaces the real one.
pub fn build_panicking_firmware() -> Result<PathBuf, String> {
    build_firmware_in("target/panic-check", &["--features", "deliberate-panic"])
}

fn build_firmware_in(target: &str, extra: &[&str]) -> Result<PathBuf, String> {
    let dir = firmware_dir();
    let target_dir = dir.join(target);
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
    let status = Command::new(cargo)
        .current_dir(&dir)
        .args(["build", "--release", "--target", "thumbv7em-none-eabihf"])
        .args(extra)
        .arg("--target-dir")
        .arg(&target_dir)
        .status()
        .map_err(|e| format!("cannot start cargo: {e}"))?;
    if !status.success() {
        return Err(format!("firmware build failed: {status}"));
    }
    Ok(target_dir.join("thumbv7em-none-eabihf/release/microvalue-firmware"))
}

/// What a firmware run in qemu printed, and whether it exited with success.
pub struct FirmwareRun {
    /// Standard output (semihosting console).
    pub stdout: String,
    /// Exit status 0.
    pub success: bool,
}

/// Longest a firmware run may take before it counts as hung.
pub const QEMU_TIMEOUT: Duration = Duration::from_secs(120);

/// Runs `elf` on qemu's mps2-an386 with `-icount shift=0` (SysTick counts
/// instructions, 40 per tick); a run that does not exit within
/// [`QEMU_TIMEOUT`] is killed and reported as an error.
pub fn run_in_qemu(elf: &Path) -> Result<FirmwareRun, String> {
    let mut child = Command::new("qemu-system-arm")
        .args(["-machine", "mps2-an386", "-cpu", "cortex-m4"])
        .args(["-display", "none", "-monitor", "none", "-serial", "null"])
        .args(["-semihosting-config", "enable=on,target=native"])
        .args(["-icount", "shift=0", "-kernel"])
        .arg(elf)
        .stdout(Stdio::piped())
        .spawn()
        .map_err(|e| {
            format!("cannot start qemu-system-arm ({e}); install it (Debian: apt-get install qemu-system-arm)")
        })?;
    let mut stdout = child.stdout.take().ok_or("qemu's stdout is not piped")?;
    // Read on a thread so that a full pipe cannot stall qemu while we wait.
    let reader = std::thread::spawn(move || {
        let mut text = String::new();
        stdout.read_to_string(&mut text).map(|_| text)
    });
    let started = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().map_err(|e| e.to_string())? {
            break status;
        }
        if started.elapsed() > QEMU_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!(
                "firmware still running after {QEMU_TIMEOUT:?}: it hangs"
            ));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let stdout = reader
        .join()
        .map_err(|_| "reading qemu's output panicked")?
        .map_err(|e| format!("reading qemu's output: {e}"))?;
    Ok(FirmwareRun {
        stdout,
        success: status.success(),
    })
}
