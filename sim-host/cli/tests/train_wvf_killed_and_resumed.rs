//! A real `microvalue train wvf` process killed with SIGKILL mid-run and continued with
//! `--resume` ends with the same weights, bit for bit, as a run that was never interrupted.
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use microvalue_cli::commands::sweep::noisy_reach_data;
use microvalue_model::checkpoint::Checkpoint;

const STEPS: u64 = 1200;

fn train(data: &Path, out: &Path, resume: bool) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_microvalue"));
    command.args(["train", "wvf", "--algo", "bcq", "--quiet", "--batch", "32"]);
    command.args(["--steps", &STEPS.to_string(), "--checkpoint-every", "100"]);
    command.arg("--data").arg(data).arg("--out").arg(out);
    if resume {
        command.arg("--resume");
    }
    command.stdout(Stdio::null());
    command
}

fn final_weights(dir: &Path) -> (u64, Vec<u8>) {
    let manifest = Checkpoint::read_manifest(dir).expect("a readable checkpoint");
    let bytes = std::fs::read(dir.join(&manifest.weights_file)).expect("weights file");
    (manifest.step, bytes)
}

#[test]
fn a_killed_training_process_resumed_gives_the_uninterrupted_weights() {
    let root: PathBuf =
        std::env::temp_dir().join(format!("microvalue-kill-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    let dataset = noisy_reach_data(40, 7);
    let data = root.join("reach.mvd");
    dataset.write(&data).unwrap();

    let whole = root.join("whole");
    assert!(train(&data, &whole, false).status().unwrap().success());

    // Kill the second run once it has written a checkpoint, well before its end.
    let killed = root.join("killed");
    let mut child = train(&data, &killed, false).spawn().unwrap();
    let started = Instant::now();
    let killed_at = loop {
        if let Ok(manifest) = Checkpoint::read_manifest(&killed) {
            if manifest.step >= 200 {
                child.kill().unwrap(); // SIGKILL on Unix
                break manifest.step;
            }
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run finished before it could be killed; raise STEPS"
        );
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no checkpoint in 2 minutes"
        );
        std::thread::sleep(Duration::from_millis(5));
    };
    child.wait().unwrap();
    let (step_after_kill, _) = final_weights(&killed);
    assert!(
        step_after_kill < STEPS,
        "killed after step {killed_at} but the checkpoint is complete"
    );

    assert!(train(&data, &killed, true).status().unwrap().success());
    let (whole_step, whole_weights) = final_weights(&whole);
    let (resumed_step, resumed_weights) = final_weights(&killed);
    assert_eq!((whole_step, resumed_step), (STEPS, STEPS));
    assert!(
        whole_weights == resumed_weights,
        "resumed from step {step_after_kill}: weights differ from the uninterrupted run"
    );
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn resume_without_a_checkpoint_says_it_starts_fresh() {
    let root: PathBuf =
        std::env::temp_dir().join(format!("microvalue-resume-empty-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    std::fs::create_dir_all(&root).unwrap();
    let data = root.join("reach.mvd");
    noisy_reach_data(4, 3).write(&data).unwrap();
    let out = root.join("fresh");
    let output = Command::new(env!("CARGO_BIN_EXE_microvalue"))
        .args([
            "train", "wvf", "--algo", "dqn", "--quiet", "--batch", "8", "--steps", "20",
        ])
        .arg("--data")
        .arg(&data)
        .arg("--out")
        .arg(&out)
        .arg("--resume")
        .output()
        .unwrap();
    assert!(output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("holds no checkpoint; starting from step 0"),
        "{stderr}"
    );
    assert_eq!(final_weights(&out).0, 20);
    std::fs::remove_dir_all(&root).unwrap();
}
