//! The C ABI from C: the examples in `runtime/capi/examples/`, built with gcc
//! against the host static library, reproduce the Rust runtime bit for bit:
//! `run_network.c` the outputs of the firmware's golden blob, `act.c` the
//! actions of a WVF controller blob; a damaged blob is reported by
//! its status message.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Mutex, PoisonError};

use microvalue_runtime::control::{
    required_scratch, Controller, DvfController, DvfReward, Objective, WvfController,
};
use microvalue_runtime::task::TaskExpr;
use microvalue_runtime::Model;
use microvalue_tests::controller_blobs::{dvf_blob, random_dvf, DvfActing, Mode, WvfTwin};
use microvalue_trainer::dvf::device::DEVICE;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The C examples built by this process, by name: the tests run in parallel
/// threads, and relinking a binary while another thread runs it fails with
/// "text file busy".
static BUILT: Mutex<BTreeMap<String, PathBuf>> = Mutex::new(BTreeMap::new());

/// The C example `name`, built once per test process.
fn c_example(name: &str) -> PathBuf {
    let mut built = BUILT.lock().unwrap_or_else(PoisonError::into_inner);
    built
        .entry(name.to_owned())
        .or_insert_with(|| build_c_example(name))
        .clone()
}

/// Builds the static library in this test's profile and target directory and
/// links the C example `name` against it.
fn build_c_example(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let profile_dir = exe.parent().and_then(Path::parent).unwrap().to_owned();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut build = Command::new(cargo);
    build
        .current_dir(workspace())
        .args(["build", "-p", "microvalue-capi"]);
    if profile_dir.ends_with("release") {
        build.arg("--release");
    }
    let status = build.status().unwrap();
    assert!(status.success(), "cargo build -p microvalue-capi failed");
    let out = profile_dir.join(format!("capi-{name}"));
    let capi = workspace().join("runtime/capi");
    let output = Command::new("gcc")
        .args(["-std=c11", "-Wall", "-Wextra", "-Werror", "-I"])
        .arg(capi.join("include"))
        .arg(capi.join(format!("examples/{name}.c")))
        .arg(profile_dir.join("libmicrovalue_capi.a"))
        .args(["-lpthread", "-ldl", "-lm", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "gcc: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    out
}

#[test]
fn c_example_reproduces_the_runtime_and_reports_bad_blobs() {
    let blob_path = workspace().join("runtime/firmware/golden/mixed.mvb");
    let blob = std::fs::read(&blob_path).unwrap();
    let model = Model::from_bytes(&blob).unwrap();
    let input = [0.1f32, -0.4, 0.0, 1.2, 0.3, -0.9, 0.5];
    let example = c_example("run_network");
    let mut scratch = vec![0u8; model.scratch_len()];
    for name in ["mix-f32", "mix-w8", "mix-w8a8"] {
        let network = model.network(name).unwrap();
        for port in 0..network.output_count() {
            let len = network.output_len(port).unwrap();
            let mut golden = vec![0.0f32; len];
            let mut executor = network.executor(&mut scratch).unwrap();
            executor.set_input(0, &input).unwrap();
            executor.run().unwrap();
            executor.read_output(port, &mut golden).unwrap();

            let output = Command::new(&example)
                .arg(&blob_path)
                .arg(name)
                .arg(port.to_string())
                .arg(len.to_string())
                .args(input.map(|v| v.to_string()))
                .output()
                .unwrap();
            let stdout = String::from_utf8_lossy(&output.stdout);
            assert!(
                output.status.success(),
                "{name}: {}",
                String::from_utf8_lossy(&output.stderr)
            );
            let from_c: Vec<u32> = stdout
                .lines()
                .map(|line| u32::from_str_radix(line, 16).unwrap())
                .collect();
            let expected: Vec<u32> = golden.iter().map(|v| v.to_bits()).collect();
            assert_eq!(from_c, expected, "{name} output {port}");
        }
    }

    let mut damaged = blob.clone();
    let last = damaged.len() - 1;
    damaged[last] ^= 0x40;
    let damaged_path =
        std::env::temp_dir().join(format!("capi-damaged-{}.mvb", std::process::id()));
    std::fs::write(&damaged_path, &damaged).unwrap();
    let output = Command::new(&example)
        .arg(&damaged_path)
        .args(["mix-f32", "0", "1", "0.5"])
        .output()
        .unwrap();
    std::fs::remove_file(&damaged_path).unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("blob checksum mismatch") && stderr.contains("status 14"),
        "{stderr}"
    );
}

fn bits(action: &microvalue_runtime::control::Action) -> Vec<String> {
    let mut lines = vec![action.index.to_string()];
    lines.extend(
        action
            .vector
            .iter()
            .chain([&action.value])
            .map(|v| format!("{:08x}", v.to_bits())),
    );
    lines
}

/// Runs `act.c` on `blob` and returns its stdout lines.
fn act_in_c(
    example: &Path,
    blob: &[u8],
    seed: u64,
    objective: &[&str],
    obs: &[f32],
) -> Vec<String> {
    let path = std::env::temp_dir().join(format!("capi-act-{}-{seed}.mvb", std::process::id()));
    std::fs::write(&path, blob).unwrap();
    let output = Command::new(example)
        .arg(&path)
        .arg(seed.to_string())
        .args(objective)
        .args(obs.iter().map(|v| v.to_string()))
        .output()
        .unwrap();
    std::fs::remove_file(&path).unwrap();
    assert!(
        output.status.success(),
        "{objective:?}, seed {seed}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .map(str::to_owned)
        .collect()
}

#[test]
fn c_example_acts_as_the_runtime_controllers() {
    let example = c_example("act");
    let observation = [0.05f32, -0.02, 0.12, 0.1, 0.0, -0.1];

    let wvf = WvfTwin::regions(1, &[8], Some(0.3)).blob(Mode::W8A8);
    let model = Model::from_bytes(&wvf).unwrap();
    let mut scratch = vec![0u8; microvalue_runtime::control::required_scratch(&model).unwrap()];
    let mut controller = WvfController::new(&model, &mut scratch).unwrap();
    // The regions WVF has no reach head, so the objectives are tasks.
    for text in ["A|!B", "(A|B)&!C"] {
        let task = TaskExpr::parse(text).unwrap();
        let action = controller
            .act(&observation, Objective::Task(&task), 0)
            .unwrap();
        let from_c = act_in_c(&example, &wvf, 0, &["task", text], &observation);
        assert_eq!(from_c, bits(&action), "{text}");
    }
}

#[test]
fn c_example_given_the_history_acts_as_a_dvf_controller_kept_across_steps() {
    let example = c_example("act");
    let acting = DvfActing {
        steps: DEVICE.sampling_steps,
        samples: DEVICE.samples as u8,
        behaviour_goals: DEVICE.behaviour_goals as u8,
        explore: 0.0,
    };
    let blob = dvf_blob(&random_dvf(5, DEVICE.shape, 16), acting, Mode::F32);
    let model = Model::from_bytes(&blob).unwrap();
    let mut scratch = vec![0u8; required_scratch(&model).unwrap()];
    let mut controller = DvfController::new(&model, &mut scratch, DvfReward::Dense).unwrap();
    let goal = ["goal", "0.1", "0.05", "0.1"];
    let mut history = Vec::new();
    // Six steps: the history grows past the L + 1 = 5 observations the condition reads, so the C
    // caller's longer history is cut as the controller's own is.
    for step in 0..6u64 {
        let t = step as f32 * 0.02;
        let observation = [0.05 + t, -0.02, 0.12 - t, 0.5, 0.0, -0.5];
        let seed = 40 + step;
        let action = controller
            .act(&observation, Objective::Goal(&[0.1, 0.05, 0.1]), seed)
            .unwrap();
        history.extend_from_slice(&observation);
        let from_c = act_in_c(&example, &blob, seed, &goal, &history);
        assert_eq!(from_c, bits(&action), "step {step}");
    }
}
