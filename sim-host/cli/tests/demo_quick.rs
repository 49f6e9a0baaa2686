//! `microvalue demo --quick` end to end: every job runs, the report holds every controller on
//! every task, and the figures clear thresholds that a broken pipeline would miss. The quick
//! run trains for seconds on 400 episodes, so the thresholds are far below the product's
//! targets; each is set well under what the quick run reaches, so only a broken stage fails it.
use std::path::PathBuf;
use std::process::Command;

use serde_json::Value;

fn success(report: &Value, controller: &str, scenario: &str, task: Option<&str>) -> f64 {
    let rows = report["evaluations"].as_array().expect("evaluations");
    let row = rows
        .iter()
        .find(|r| {
            r["controller"] == controller
                && r["result"]["scenario"] == scenario
                && r["result"]["task"].as_str() == task
        })
        .unwrap_or_else(|| panic!("no row for {controller} on {scenario} {task:?}"));
    row["result"]["success_rate"]
        .as_f64()
        .expect("success_rate")
}

#[test]
fn the_quick_demo_writes_a_report_whose_figures_clear_their_thresholds() {
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("demo-quick");
    let _ = std::fs::remove_dir_all(&out);
    let status = Command::new(env!("CARGO_BIN_EXE_microvalue"))
        .args(["demo", "--quick", "--out"])
        .arg(&out)
        .status()
        .expect("run microvalue demo");
    assert!(status.success(), "demo failed: {status}");
    for file in ["report.md", "report.json", "success.png", "costs.png"] {
        assert!(out.join(file).is_file(), "{file} missing");
    }
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert!(success(&report, "oracle", "reach", None) >= 0.95);
    assert!(success(&report, "noisy behaviour", "reach", None) >= 0.8);
    assert!(success(&report, "WVF-DQN (f32 checkpoint)", "reach", None) >= 0.5);
    assert!(success(&report, "WVF-BCQ (f32 checkpoint)", "reach", None) >= 0.5);
    assert!(success(&report, "DVF (f32 checkpoint)", "reach", None) >= 0.5);
    for model in ["WVF-DQN", "WVF-BCQ", "DVF"] {
        for mode in ["f32", "w8", "w8a8"] {
            let blob = success(&report, &format!("{model} {mode} blob"), "reach", None);
            assert!(blob >= 0.5, "{model} {mode} blob: {blob}");
        }
    }
    assert!(success(&report, "oracle", "regions4", Some("A")) >= 0.8);
    assert!(
        success(
            &report,
            "WVF-BCQ (f32 checkpoint)",
            "regions4",
            Some("A | B")
        ) >= 0.3
    );
    assert!(success(&report, "DVF (f32 checkpoint)", "regions4", Some("A | B")) >= 0.3);
    let exports = report["exports"].as_array().unwrap();
    assert_eq!(
        exports.len(),
        2 * 3 * 3,
        "every model of both scenarios in three modes"
    );
    for export in exports {
        let blob = export["report"]["blob_bytes"].as_u64().unwrap();
        assert!(blob > 1_000, "blob of {} bytes", blob);
    }
    let in_the_loop: Vec<&Value> = report["evaluations"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["pil"].is_object())
        .collect();
    assert_eq!(
        in_the_loop.len(),
        3,
        "WVF-DQN, WVF-BCQ and DVF w8a8 blobs on reach"
    );
    for row in in_the_loop {
        let instructions = row["pil"]["mean_instructions"].as_f64().unwrap();
        // The device budgets: 1.0 M (WVF) and 6.7 M (DVF) instructions per control step.
        assert!(
            instructions > 1_000.0 && instructions < 6.7e6,
            "{instructions}"
        );
        assert!(row["result"]["success_rate"].as_f64().unwrap() >= 0.5);
    }
    let jobs = report["timings"].as_array().unwrap().len();
    assert_eq!(jobs, std::fs::read_dir(out.join("jobs")).unwrap().count());
}

/// Without qemu the demo stops before its first job with the error that names the installer,
/// instead of failing at its first firmware minutes later.
#[test]
fn the_demo_without_qemu_stops_at_once_and_says_how_to_install_it() {
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("demo-no-qemu");
    let _ = std::fs::remove_dir_all(&out);
    let output = Command::new(env!("CARGO_BIN_EXE_microvalue"))
        .args(["demo", "--quick", "--out"])
        .arg(&out)
        .env("MICROVALUE_QEMU", out.join("no-such-qemu"))
        .output()
        .expect("run microvalue demo");
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("install-toolchain.sh"), "{stderr}");
    assert!(
        !out.exists(),
        "the demo wrote {} before stopping",
        out.display()
    );
}
