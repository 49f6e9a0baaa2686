//! `microvalue convert DATA --npz OUT` writes the archive `collect --npz` writes for the same
//! dataset, and refuses a damaged dataset without writing anything.
mod common;

use common::{microvalue, path, temp};

#[test]
fn convert_writes_what_collect_writes_and_refuses_a_damaged_dataset() {
    let (data, collected, converted) = (
        temp("convert", "d.mvd"),
        temp("convert", "c.npz"),
        temp("convert", "v.npz"),
    );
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
