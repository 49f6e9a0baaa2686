//! The planar puck task through the command line at its own widths (observation 4, goal 2,
//! 2-D actions from a table of 9): collect, write the .npz, import it back, train WVF discrete
//! BCQ and the DVF, export w8a8, evaluate in process and as firmware in qemu, which act alike;
//! `inspect` and `act` speak the blob's widths. (Success of fully trained models:
//! `bash sim-host/measure-planar.sh`.)
mod common;

use std::io::Write as _;
use std::process::{Command, Stdio};

use common::{microvalue, path, temp};

fn ok(args: &[&str]) -> String {
    let run = microvalue(args);
    assert!(run.status.success(), "{args:?}: {run:?}");
    String::from_utf8(run.stdout).unwrap()
}

fn eval_json(blob: &str, episodes: &str, pil: bool) -> serde_json::Value {
    let mut args = vec![
        "planar",
        "eval",
        "--model",
        blob,
        "--episodes",
        episodes,
        "--json",
    ];
    if pil {
        args.push("--pil");
    }
    serde_json::from_str(ok(&args).trim()).unwrap()
}

#[test]
fn planar_data_trains_exports_and_acts_at_its_own_widths_in_process_and_in_qemu() {
    let file = |name| temp("planar", name);
    let (collected, npz, data, checkpoint, blob) = (
        file("c.mvd"),
        file("p.npz"),
        file("p.mvd"),
        file("wvf"),
        file("w8a8.mvb"),
    );
    let said = ok(&[
        "planar",
        "collect",
        "--episodes",
        "300",
        "--seed",
        "0",
        "--out",
        path(&collected),
        "--npz",
        path(&npz),
    ]);
    assert!(said.starts_with("300 episodes"), "{said}");
    let said = ok(&[
        "import",
        "npz",
        path(&npz),
        "--out",
        path(&data),
        "--success-distance",
        "0.05",
        "--goal-in-observation",
        "0,1",
    ]);
    assert!(
        said.contains("observation 4 numbers, goal 2, action 2"),
        "{said}"
    );
    ok(&[
        "train",
        "wvf",
        "--algo",
        "bcq",
        "--data",
        path(&data),
        "--out",
        path(&checkpoint),
        "--steps",
        "2000",
        "--batch",
        "128",
        "--quiet",
    ]);
    ok(&[
        "export",
        "--checkpoint",
        path(&checkpoint),
        "--mode",
        "w8a8",
        "--calibration",
        path(&data),
        "--out",
        path(&blob),
    ]);
    let said = ok(&["inspect", path(&blob)]);
    assert!(said.contains("observation 4, action 2, goal 2"), "{said}");
    assert!(
        said.contains("achieved goal: observation values [0, 1]"),
        "{said}"
    );

    // The noisy behaviour reaches every goal within 60 actions; the learned controller reaches
    // them in fewer. 100 episodes at the true rate of 100% (in the measurement) leave no failure
    // with probability 1; 90% gives room for a worse seed.
    let host = eval_json(path(&blob), "100", false);
    let rate = host["success_rate"].as_f64().unwrap();
    assert!(rate >= 0.9, "{host}");
    // The firmware computes the host's integer arithmetic bit for bit: the same episodes go
    // the same way.
    let (host, device) = (
        eval_json(path(&blob), "8", false),
        eval_json(path(&blob), "8", true),
    );
    for key in ["successes", "mean_length"] {
        assert_eq!(host[key], device[key], "{key}: {host} vs {device}");
    }
    assert!(
        device["mean_instructions"].as_f64().unwrap() > 0.0,
        "{device}"
    );

    // The Panda simulation refuses it up front, naming both shapes.
    let refused = microvalue(&[
        "eval",
        "--scenario",
        "reach",
        "--episodes",
        "1",
        "--model",
        path(&blob),
    ]);
    assert!(!refused.status.success());
    let said = String::from_utf8_lossy(&refused.stderr);
    assert!(
        said.contains("observations of 4, goals of 2 and actions of 2 numbers; the Panda simulation has 6, 3 and 3"),
        "{said}"
    );

    // `act` takes the blob's widths and names both on a request of the Panda's.
    let mut act = Command::new(env!("CARGO_BIN_EXE_microvalue"))
        .args(["act", "--model", path(&blob)])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    act.stdin
        .take()
        .unwrap()
        .write_all(
            b"{\"observation\": [0.1, 0.0, 0.0, 0.0], \"goal\": [0.3, 0.0]}\n\
              {\"observation\": [0.1, 0.0, 0.0, 0.0], \"goal\": [0.3, 0.0, 0.1]}\n",
        )
        .unwrap();
    let out = act.wait_with_output().unwrap();
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    // Towards +x: the table's entry (1, 0).
    assert_eq!(
        lines[0]["action"],
        serde_json::json!([1.0, 0.0]),
        "{lines:?}"
    );
    assert_eq!(
        lines[1]["error"], "the goal has 3 numbers, the model needs 2",
        "{lines:?}"
    );

    // The DVF at the same widths, briefly trained: its 2-D futures, 9 actions and learned
    // reward run the same on the device as on the host.
    let (dvf, dvf_blob) = (file("dvf"), file("dvf.mvb"));
    ok(&[
        "train",
        "dvf",
        "--data",
        path(&data),
        "--out",
        path(&dvf),
        "--steps",
        "200",
        "--batch",
        "32",
        "--hidden",
        "16",
        "--quiet",
    ]);
    ok(&[
        "export",
        "--checkpoint",
        path(&dvf),
        "--mode",
        "w8a8",
        "--calibration",
        path(&data),
        "--samples",
        "2",
        "--sampler-steps",
        "2",
        "--learned-reward",
        "--out",
        path(&dvf_blob),
    ]);
    let said = ok(&["inspect", path(&dvf_blob)]);
    assert!(said.contains("observation 4, action 2, goal 2"), "{said}");
    for reward in ["dense", "learned"] {
        let args = |pil: bool| {
            let mut args = vec![
                "planar",
                "eval",
                "--model",
                path(&dvf_blob),
                "--episodes",
                "2",
                "--json",
                "--reward",
                reward,
            ];
            if pil {
                args.push("--pil");
            }
            serde_json::from_str::<serde_json::Value>(ok(&args).trim()).unwrap()
        };
        let (host, device) = (args(false), args(true));
        for key in ["successes", "mean_length"] {
            assert_eq!(host[key], device[key], "{reward} {key}: {host} vs {device}");
        }
    }
    let golden = |blob: &std::path::Path| format!("{}.golden.json", blob.display()).into();
    let goldens: [std::path::PathBuf; 2] = [golden(&blob), golden(&dvf_blob)];
    for f in [collected, npz, data, blob, dvf_blob]
        .into_iter()
        .chain(goldens)
    {
        std::fs::remove_file(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
    }
    for dir in [checkpoint, dvf] {
        std::fs::remove_dir_all(dir).unwrap();
    }
}
