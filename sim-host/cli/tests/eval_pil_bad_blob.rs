//! `microvalue eval --pil` checks a blob on the host, with the runtime's error, before it
//! builds the firmware: a damaged blob fails at once, not after a firmware build and a boot in
//! which the firmware refuses it.
use std::process::Command;

use microvalue_export::samples::{dataset, wvf_source};
use microvalue_export::source::Source;
use microvalue_export::{export, ExportOptions, Mode};

#[test]
fn a_truncated_blob_is_refused_on_the_host_before_any_firmware_build() {
    let options = ExportOptions {
        mode: Mode::W8,
        goals: 4,
        probes: 100,
        agreement_states: 0,
        ..ExportOptions::default()
    };
    let blob = export(&Source::Wvf(wvf_source(true)), Some(&dataset(10)), &options)
        .unwrap()
        .blob;
    let path = std::env::temp_dir().join(format!("microvalue-pil-cut-{}.mvb", std::process::id()));
    std::fs::write(&path, &blob[..blob.len() / 2]).unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_microvalue"))
        .args([
            "eval",
            "--pil",
            "--scenario",
            "regions4",
            "--task",
            "A",
            "--episodes",
            "1",
        ])
        .arg("--model")
        .arg(&path)
        .output()
        .unwrap();
    std::fs::remove_file(&path).unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("not a valid model blob"), "{stderr}");
    assert!(!stderr.contains("serial link"), "{stderr}");
}
