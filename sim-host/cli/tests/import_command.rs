//! `microvalue import npz`: a D4RL-keyed archive (ours, and one NumPy wrote compressed with
//! other dtypes) becomes the dataset it came from; a malformed one gives one error line, a
//! non-zero exit and no output file.
//!
//! The NumPy cases run when `MICROVALUE_PYTHON` names a Python with NumPy
//! (`tests/run-all.sh` creates one); without it they say so on stderr.
mod common;

use std::path::Path;
use std::process::{Command, Output};

use common::{microvalue, path, temp};

use microvalue_model::dataset::Dataset;

/// `import npz INPUT --out OUT` with the Panda's success distance.
fn import(input: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "import",
        "npz",
        path(input),
        "--out",
        path(out),
        "--success-distance",
        "0.05",
    ];
    args.extend_from_slice(extra);
    microvalue(&args)
}

/// Every logged number of `imported` equals `collected`'s.
fn assert_same_transitions(collected: &Dataset, imported: &Dataset) {
    assert_eq!(collected.episodes.len(), imported.episodes.len());
    for (a, b) in collected.episodes.iter().zip(&imported.episodes) {
        assert_eq!(a.desired_goal, b.desired_goal);
        assert_eq!(a.final_observation, b.final_observation);
        assert_eq!((a.terminated, a.truncated), (b.terminated, b.truncated));
        assert_eq!(a.steps.len(), b.steps.len());
        for (x, y) in a.steps.iter().zip(&b.steps) {
            assert_eq!(x.observation, y.observation);
            assert_eq!(x.action, y.action);
            assert_eq!(x.action_index, y.action_index);
            assert_eq!(x.reward, y.reward);
            assert_eq!(x.achieved_goal, y.achieved_goal);
        }
    }
    assert_eq!(collected.meta.action_table, imported.meta.action_table);
}

/// Runs `script` with NumPy on `args`, or says why not and returns false.
fn numpy(script: &str, args: &[&str]) -> bool {
    let Some(python) = std::env::var_os("MICROVALUE_PYTHON") else {
        eprintln!(
            "import_command: MICROVALUE_PYTHON is not set, NumPy-written archives not checked"
        );
        return false;
    };
    let run = Command::new(python)
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .unwrap();
    assert!(run.status.success(), "{run:?}");
    true
}

#[test]
fn an_archive_imports_as_the_dataset_it_came_from_and_a_bad_one_writes_nothing() {
    let (data, npz, out) = (
        temp("import", "d.mvd"),
        temp("import", "d.npz"),
        temp("import", "i.mvd"),
    );
    let collect = microvalue(&[
        "collect",
        "--scenario",
        "reach",
        "--episodes",
        "12",
        "--seed",
        "3",
        "--out",
        path(&data),
        "--npz",
        path(&npz),
    ]);
    assert!(collect.status.success(), "{collect:?}");
    let collected = Dataset::read(&data).unwrap();

    let imported = import(&npz, &out, &["--goal-step", "0.05"]);
    assert!(imported.status.success(), "{imported:?}");
    let said = String::from_utf8_lossy(&imported.stdout);
    assert!(said.contains("12 episodes"), "{said}");
    assert!(
        said.contains("mean 0.0000, max 0.0000"),
        "the noisy behaviour executes table entries: {said}"
    );
    let dataset = Dataset::read(&out).unwrap();
    assert_same_transitions(&collected, &dataset);
    // The achieved goal is found as the next observation's TCP position.
    assert_eq!(dataset.meta.goal_in_observation, Some(vec![0, 1, 2]));
    assert_eq!(dataset.meta.success_distance, 0.05);

    // NumPy's savez_compressed, float64 observations, integer flags: the same dataset.
    let compressed = temp("import", "c.npz");
    let resave = "import sys, numpy as np\n\
        d = dict(np.load(sys.argv[1]))\n\
        d['observations'] = d['observations'].astype(np.float64)\n\
        d['terminals'] = d['terminals'].astype(np.int64)\n\
        np.savez_compressed(sys.argv[2], **d)";
    if numpy(resave, &[path(&npz), path(&compressed)]) {
        let again = temp("import", "again.mvd");
        let imported = import(&compressed, &again, &["--goal-step", "0.05"]);
        assert!(imported.status.success(), "{imported:?}");
        assert_same_transitions(&collected, &Dataset::read(&again).unwrap());
        std::fs::remove_file(again).unwrap();

        // A NaN written by NumPy: one line naming the key, episode and step.
        let nan = "import sys, numpy as np\n\
            d = dict(np.load(sys.argv[1]))\n\
            d['actions'][0, 1] = np.nan\n\
            np.savez(sys.argv[2], **d)";
        assert!(numpy(nan, &[path(&npz), path(&compressed)]));
        let refused = import(&compressed, &out, &[]);
        assert!(!refused.status.success());
        let said = String::from_utf8_lossy(&refused.stderr);
        assert_eq!(said.lines().count(), 1, "{said}");
        assert!(
            said.contains("actions: episode 0, step 0: NaN is not finite"),
            "{said}"
        );
        std::fs::remove_file(&compressed).unwrap();
    }

    // A damaged archive: one line, a non-zero exit, and the output file not written.
    std::fs::remove_file(&out).unwrap();
    let bytes = std::fs::read(&npz).unwrap();
    std::fs::write(&npz, &bytes[..bytes.len() / 2]).unwrap();
    let refused = import(&npz, &out, &[]);
    assert!(!refused.status.success());
    let said = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(said.lines().count(), 1, "{said}");
    assert!(said.contains("not a readable .npz"), "{said}");
    assert!(!out.exists());
    for file in [data, npz] {
        std::fs::remove_file(file).unwrap();
    }
}
