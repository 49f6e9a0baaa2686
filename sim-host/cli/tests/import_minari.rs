//! `microvalue import minari` on datasets real Minari wrote (`sim-host/tests/data/make_minari.py`,
//! run by `MICROVALUE_MINARI_PYTHON`, a Python with minari and h5py that `tests/run-all.sh`
//! installs): the import equals the same transitions imported from an `.npz`, takes goal
//! and action bounds from the metadata, and every damaged copy gives its one-line error,
//! a non-zero exit and no output file. Without that Python the test says so on stderr.
mod common;

use std::process::Command;

use common::{microvalue, path, temp};

use microvalue_model::dataset::Dataset;

#[test]
fn a_minari_dataset_imports_as_its_transitions_and_each_damaged_copy_is_refused() {
    let Some(python) = std::env::var_os("MICROVALUE_MINARI_PYTHON") else {
        eprintln!("import_minari: MICROVALUE_MINARI_PYTHON is not set, Minari import not checked");
        return;
    };
    let root = temp("minari", "root");
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/data/make_minari.py");
    let made = Command::new(python)
        .args([script, path(&root), "40"])
        .output()
        .unwrap();
    assert!(made.status.success(), "{made:?}");

    let (from_minari, from_npz) = (root.join("m.mvd"), root.join("n.mvd"));
    let minari = microvalue(&[
        "import",
        "minari",
        path(&root.join("point/reach-v0")),
        "--out",
        path(&from_minari),
        "--success-distance",
        "0.1",
    ]);
    assert!(minari.status.success(), "{minari:?}");
    let said = String::from_utf8_lossy(&minari.stdout);
    assert!(said.contains("40 episodes"), "{said}");
    assert!(
        said.contains("observation 4 numbers, goal 2, action 2"),
        "{said}"
    );
    let npz = microvalue(&[
        "import",
        "npz",
        path(&root.join("reach.npz")),
        "--out",
        path(&from_npz),
        "--success-distance",
        "0.1",
        "--goal-range=-2,-2:2,2",
    ]);
    assert!(npz.status.success(), "{npz:?}");

    let (a, b) = (
        Dataset::read(&from_minari).unwrap(),
        Dataset::read(&from_npz).unwrap(),
    );
    assert_eq!(
        a.episodes, b.episodes,
        "the same transitions through both readers"
    );
    assert_eq!(a.meta.action_table, b.meta.action_table);
    assert_eq!(
        (a.meta.scenario.as_str(), a.meta.behaviour.as_str()),
        ("point/reach-v0", "noisy")
    );
    // Goal bounds from the metadata's desired_goal space; the goal found in the observation.
    assert_eq!(a.meta.goal_range, (vec![-2.0, -2.0], vec![2.0, 2.0]));
    assert_eq!(a.meta.goal_in_observation, Some(vec![0, 1]));
    assert_eq!(a.meta.action_table.len(), 9);

    for entry in std::fs::read_dir(&root).unwrap() {
        let dir = entry.unwrap().path();
        let Some(name) = dir
            .file_name()
            .and_then(|n| n.to_str())
            .filter(|n| n.starts_with("bad-"))
        else {
            continue;
        };
        let expected = std::fs::read_to_string(dir.join("expected.txt")).unwrap();
        let out = root.join(format!("{name}.mvd"));
        let refused = microvalue(&[
            "import",
            "minari",
            path(&dir),
            "--out",
            path(&out),
            "--success-distance",
            "0.1",
        ]);
        assert!(!refused.status.success(), "{name}: {refused:?}");
        let said = String::from_utf8_lossy(&refused.stderr);
        assert_eq!(said.lines().count(), 1, "{name}: {said}");
        assert!(
            said.contains(&expected),
            "{name}: expected {expected:?} in {said}"
        );
        assert!(!out.exists(), "{name}: an output file was written");
    }
    std::fs::remove_dir_all(&root).unwrap();
}
