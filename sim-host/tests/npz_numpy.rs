//! The `.npz` export read back by real NumPy.
//!
//! Runs when `MICROVALUE_PYTHON` names a Python with NumPy (`tests/run-all.sh`
//! creates one in a virtual environment and fails if it cannot); without it the
//! test says so on stderr and checks nothing.
use std::process::Command;

use microvalue_sim::collect::collect;
use microvalue_sim::env::EnvConfig;
use microvalue_sim::policy::{NoisyReacher, NoisyReacherSettings};
use microvalue_sim::scenario::Scenario;

/// Loads the archive with NumPy and prints, per key, dtype and shape, then the
/// sums the test compares with the dataset's own.
const READER: &str = r#"
import sys, numpy as np
d = np.load(sys.argv[1])
for k in sorted(d.files):
    print(k, d[k].dtype, d[k].shape)
print("sums", int(d["terminals"].sum()), int(d["timeouts"].sum()), repr(float(d["rewards"].astype(np.float64).sum())), repr(float(d["observations"][:, 2].astype(np.float64).sum())))
"#;

#[test]
fn numpy_reads_the_npz_export() {
    let Some(python) = std::env::var_os("MICROVALUE_PYTHON") else {
        eprintln!("numpy_reads_the_npz_export: MICROVALUE_PYTHON is not set, NumPy check not run");
        return;
    };
    let scenario = Scenario::regions4(0);
    let config = EnvConfig::default();
    let make = || NoisyReacher::new(NoisyReacherSettings::default());
    let dataset = collect(&config, &scenario, "noisy", make, 20, 5, &|| {});
    let dir = std::env::temp_dir().join(format!("microvalue-npz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("data.npz");
    dataset.write_npz(&path).unwrap();

    let output = Command::new(python)
        .arg("-c")
        .arg(READER)
        .arg(&path)
        .output()
        .expect("MICROVALUE_PYTHON runs");
    std::fs::remove_dir_all(&dir).unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&output.stderr)
    );

    let n = dataset.transitions();
    let steps = || dataset.episodes.iter().flat_map(|e| e.steps.iter());
    let terminals = dataset.episodes.iter().filter(|e| e.terminated).count();
    let timeouts = dataset.episodes.iter().filter(|e| e.truncated).count();
    let rewards: f64 = steps().map(|s| f64::from(s.reward)).sum();
    let heights: f64 = steps().map(|s| f64::from(s.observation[2])).sum();
    let expected = [
        format!("achieved_goals float32 ({n}, 3)"),
        format!("action_indices uint16 ({n},)"),
        format!("actions float32 ({n}, 3)"),
        format!("desired_goals float32 ({n}, 3)"),
        format!("next_observations float32 ({n}, 6)"),
        format!("observations float32 ({n}, 6)"),
        format!("rewards float32 ({n},)"),
        format!("terminals bool ({n},)"),
        format!("timeouts bool ({n},)"),
    ];
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines[..expected.len()], expected, "{stdout}");
    let sums: Vec<f64> = lines[expected.len()]
        .strip_prefix("sums ")
        .expect("the sums line")
        .split(' ')
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(sums[0], terminals as f64);
    assert_eq!(sums[1], timeouts as f64);
    // Rewards are -1 and 0, so their sums are exact; NumPy adds the heights
    // pairwise, in another order, so those agree to rounding.
    assert_eq!(sums[2], rewards);
    assert!(
        (sums[3] - heights).abs() < 1e-9 * n as f64,
        "{sums:?} {heights}"
    );
}
