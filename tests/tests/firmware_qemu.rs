//! The firmware in qemu computes what the host runtime computes, bit for bit,
//! in all three dense modes.

use std::fs;

use microvalue_tests::firmware::{
    build_firmware, build_panicking_firmware, golden_sets, host_output_lines, run_in_qemu,
};

/// The embedded golden files are exactly what the generator writes today;
/// `MICROVALUE_BLESS=1` rewrites them after a deliberate change.
#[test]
fn golden_files_match_the_generator() {
    let bless = std::env::var_os("MICROVALUE_BLESS").is_some();
    for set in golden_sets() {
        let files = [
            (set.blob_path(), set.model.blob.clone()),
            (set.inputs_path(), set.inputs_bytes()),
        ];
        for (path, bytes) in files {
            if bless {
                fs::write(&path, &bytes).expect("golden file writable");
            }
            let on_disk = fs::read(&path).expect("golden file present");
            assert!(
                on_disk == bytes,
                "{} differs from the generator; run with MICROVALUE_BLESS=1 if the change is deliberate",
                path.display()
            );
        }
    }
}

#[test]
fn firmware_outputs_equal_host_outputs_bit_for_bit() {
    let elf = build_firmware().expect("firmware builds");
    let run = run_in_qemu(&elf).expect("qemu runs");
    assert!(run.success, "firmware failed:\n{}", run.stdout);
    assert!(run.stdout.lines().any(|l| l == "done"), "{}", run.stdout);
    let firmware: Vec<&str> = run
        .stdout
        .lines()
        .filter(|l| l.starts_with("output "))
        .collect();
    let mut host = Vec::new();
    for set in golden_sets() {
        host.extend(host_output_lines(&set).expect("host runtime runs the golden sets"));
    }
    for mode in [
        "mix-f32",
        "mix-w8",
        "mix-w8a8",
        "bench-f32",
        "bench-w8",
        "bench-w8a8",
    ] {
        assert!(
            host.iter().any(|l| l.contains(&format!(" {mode} "))),
            "no output of {mode}"
        );
    }
    assert_eq!(firmware.len(), host.len(), "{}", run.stdout);
    for (device, host) in firmware.iter().zip(&host) {
        assert_eq!(*device, host.as_str());
    }
}

#[test]
fn a_panic_exits_qemu_with_failure() {
    let elf = build_panicking_firmware().expect("firmware builds");
    let run = run_in_qemu(&elf).expect("qemu runs");
    assert!(!run.success, "{}", run.stdout);
    assert!(run.stdout.contains("panic"), "{}", run.stdout);
}
