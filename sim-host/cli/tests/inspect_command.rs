//! `microvalue inspect`: a good blob is described (text and JSON); a truncated,
//! corrupted or foreign file gives one clear line on stderr and a non-zero exit,
//! never a panic.
use std::path::{Path, PathBuf};
use std::process::Command;

use microvalue_export::samples::{dataset, wvf_source};
use microvalue_export::source::Source;
use microvalue_export::{export, ExportOptions, Mode};

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("microvalue-inspect-{}-{name}", std::process::id()))
}

fn inspect(path: &Path, json: bool) -> std::process::Output {
    let mut command = Command::new(env!("CARGO_BIN_EXE_microvalue"));
    command.arg("inspect").arg(path);
    if json {
        command.arg("--json");
    }
    command.output().expect("the binary runs")
}

fn blob() -> Vec<u8> {
    let options = ExportOptions {
        mode: Mode::W8A8,
        goals: 4,
        probes: 100,
        agreement_states: 0,
        ..ExportOptions::default()
    };
    export(&Source::Wvf(wvf_source(true)), Some(&dataset(10)), &options)
        .unwrap()
        .blob
}

#[test]
fn a_blob_is_described_with_its_networks_and_controller() {
    let path = temp("good.mvb");
    std::fs::write(&path, blob()).unwrap();
    let out = inspect(&path, false);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("network q: inputs [12]"), "{text}");
    assert!(text.contains("w8a8"), "{text}");
    assert!(text.contains("controller: wvf"), "{text}");
    let out = inspect(&path, true);
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["networks"][1]["name"], "behaviour");
    assert_eq!(json["goals"], 4);
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn bad_files_give_one_line_and_a_failure_exit() {
    let good = blob();
    let mut corrupted = good.clone();
    let middle = corrupted.len() / 2;
    corrupted[middle] ^= 0x5a;
    let mut wrong_version = good.clone();
    wrong_version[4] = 99;
    let cases: [(&str, Vec<u8>, &str); 5] = [
        ("empty", Vec::new(), "truncated"),
        ("truncated", good[..good.len() - 7].to_vec(), "truncated"),
        ("corrupted", corrupted, "CRC"),
        ("version", wrong_version, "version"),
        ("text", b"not a model blob at all".to_vec(), "magic"),
    ];
    for (name, bytes, expect) in cases {
        let path = temp(name);
        std::fs::write(&path, bytes).unwrap();
        let out = inspect(&path, false);
        let stderr = String::from_utf8(out.stderr).unwrap();
        assert_eq!(out.status.code(), Some(1), "{name}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{name}: {stderr}");
        assert!(
            stderr.to_lowercase().contains(&expect.to_lowercase()),
            "{name}: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{name}: {stderr}");
        std::fs::remove_file(&path).unwrap();
    }
    let out = inspect(&temp("missing"), false);
    assert_eq!(out.status.code(), Some(1));
}

#[test]
fn a_file_larger_than_any_blob_is_refused_without_being_read() {
    // Sparse: 1 GiB of file, no disk and, unless it is read, no memory.
    let path = temp("huge.mvb");
    let file = std::fs::File::create(&path).unwrap();
    file.set_len(1 << 30).unwrap();
    drop(file);
    for args in [&["inspect"][..], &["act", "--model"][..]] {
        let output = Command::new(env!("CARGO_BIN_EXE_microvalue"))
            .args(args)
            .arg(&path)
            .output()
            .unwrap();
        assert!(!output.status.success());
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            stderr.contains("1073741824 bytes, more than the 4194304 a model blob may have"),
            "{args:?}: {stderr}"
        );
    }
    std::fs::remove_file(&path).unwrap();
}
