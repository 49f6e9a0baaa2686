//! `microvalue convert DATA --npz OUT` writes the archive `collect --npz` writes for the same
//! dataset, and refuses a damaged dataset without writing anything.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("microvalue-convert-{}-{name}", std::process::id()))
}

fn microvalue(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_microvalue"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn path(p: &Path) -> &str {
    p.to_str().expect("temporary paths are UTF-8")
}

#[test]
fn convert_writes_what_collect_writes_and_refuses_a_damaged_dataset() {
    let (data, collected, converted) = (temp("d.mvd"), temp("c.npz"), temp("v.npz"));
    let collect = microvalue(&[
        "collect",
        "--scenario",
        "reach",
        "--episodes",
        "3",
        "--seed",
        "5",
        "--out",
        path(&data),
        "--npz",
        path(&collected),
    ]);
    assert!(collect.status.success(), "{collect:?}");
    let convert = microvalue(&["convert", path(&data), "--npz", path(&converted)]);
    assert!(convert.status.success(), "{convert:?}");
    let said = String::from_utf8_lossy(&convert.stdout);
    assert!(said.contains("3 episodes"), "{said}");
    assert_eq!(
        std::fs::read(&collected).unwrap(),
        std::fs::read(&converted).unwrap()
    );

    // A truncated dataset: one line naming the problem, a non-zero exit, no output file.
    let bytes = std::fs::read(&data).unwrap();
    std::fs::write(&data, &bytes[..bytes.len() / 2]).unwrap();
    std::fs::remove_file(&converted).unwrap();
    let refused = microvalue(&["convert", path(&data), "--npz", path(&converted)]);
    assert!(!refused.status.success());
    let said = String::from_utf8_lossy(&refused.stderr);
    assert!(said.contains("truncated"), "{said}");
    assert!(!converted.exists());
    for file in [data, collected] {
        std::fs::remove_file(file).unwrap();
    }
}
