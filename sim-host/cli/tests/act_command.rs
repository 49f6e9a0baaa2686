//! `microvalue act`: one JSON request per stdin line, one JSON answer per line;
//! a malformed line gets an error line and the process carries on.
use std::io::Write;
use std::process::{Command, Stdio};

use microvalue_export::acting::with_controller;
use microvalue_export::samples::{dataset, dvf_source, wvf_source};
use microvalue_export::source::Source;
use microvalue_export::{export, ExportOptions, Mode};
use microvalue_runtime::control::{DvfReward, Objective};
use microvalue_runtime::Model;

fn blob(source: Source) -> Vec<u8> {
    blob_with(source, false)
}

/// A small w8 blob of `source`, with the DVF's learned reward network when `learned_reward`.
fn blob_with(source: Source, learned_reward: bool) -> Vec<u8> {
    let options = ExportOptions {
        learned_reward,
        mode: Mode::W8,
        goals: 4,
        probes: 100,
        samples: 2,
        sampler_steps: 2,
        agreement_states: 0,
        ..ExportOptions::default()
    };
    export(&source, Some(&dataset(10)), &options).unwrap().blob
}

/// The answers of `microvalue act --model` to `lines`.
fn act(blob: &[u8], name: &str, lines: &[&str]) -> Vec<serde_json::Value> {
    let mut input = Vec::new();
    for line in lines {
        writeln!(input, "{line}").unwrap();
    }
    act_bytes(blob, name, &[], &input)
}

/// The answers of `microvalue act --model` (with `options` after it) to the raw bytes
/// `input` on its stdin.
fn act_bytes(blob: &[u8], name: &str, options: &[&str], input: &[u8]) -> Vec<serde_json::Value> {
    let path =
        std::env::temp_dir().join(format!("microvalue-act-{}-{name}.mvb", std::process::id()));
    std::fs::write(&path, blob).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_microvalue"))
        .args(["act", "--model"])
        .arg(&path)
        .args(options)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    // Written from a thread: the answers to a long input fill stdout's pipe before it ends.
    let input = input.to_vec();
    let writer = std::thread::spawn(move || stdin.write_all(&input));
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap().unwrap();
    std::fs::remove_file(&path).unwrap();
    assert!(out.status.success());
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

const OBS: &str = "[0.02, -0.03, 0.12, 0.1, 0.0, -0.2]";

#[test]
fn a_wvf_blob_answers_every_line_and_survives_bad_ones() {
    let blob = blob(Source::Wvf(wvf_source(true)));
    let lines = [
        format!(r#"{{"observation": {OBS}, "task": "A|B"}}"#),
        "this is not json".to_string(),
        r#"{"observation": [1.0, 2.0], "task": "A"}"#.to_string(),
        format!(r#"{{"observation": {OBS}, "task": "A&&"}}"#),
        format!(r#"{{"observation": {OBS}}}"#),
        format!(r#"{{"observation": {OBS}, "task": "!A", "seed": 3}}"#),
    ];
    let lines: Vec<&str> = lines.iter().map(String::as_str).collect();
    let answers = act(&blob, "wvf", &lines);
    assert_eq!(answers.len(), lines.len(), "{answers:?}");
    for bad in [1, 2, 3, 4] {
        assert!(
            answers[bad]["error"].is_string(),
            "line {bad}: {}",
            answers[bad]
        );
    }
    assert_eq!(
        answers[2]["error"], "the observation has 2 numbers, the model needs 6",
        "the short observation's answer says what is wrong with it"
    );
    // The process's answers are the runtime controller's own choices.
    let model = Model::from_bytes(&blob).unwrap();
    let obs = [0.02, -0.03, 0.12, 0.1, 0.0, -0.2];
    for (line, task) in [(0, "A|B"), (5, "!A")] {
        let task = task.parse().unwrap();
        let want = with_controller(&model, DvfReward::Dense, |c| {
            Ok(c.act(&obs, Objective::Task(&task), 0)?)
        })
        .unwrap();
        assert_eq!(answers[line]["index"], want.index, "{}", answers[line]);
        let action: Vec<f32> = serde_json::from_value(answers[line]["action"].clone()).unwrap();
        assert_eq!(action, *want.vector);
    }
}

#[test]
fn a_dvf_blob_is_seeded_and_remembers_its_history_until_reset() {
    let blob = blob(Source::Dvf(dvf_source()));
    let first =
        format!(r#"{{"observation": {OBS}, "goal": [0.1, 0.0, 0.1], "seed": 5, "reset": true}}"#);
    let flat = format!(r#"{{"observation": {OBS}, "goal": [0.1, 0.0]}}"#);
    let answers = act(&blob, "dvf", &[&first, "{", &first, &first, &flat]);
    assert_eq!(answers.len(), 5);
    assert!(answers[1]["error"].is_string());
    assert_eq!(
        answers[4]["error"], "the goal has 2 numbers, the model needs 3",
        "the short goal's answer says what is wrong with it"
    );
    // A reset and the same seed give the same answer.
    assert_eq!(answers[0], answers[2]);
    assert!(answers[3]["index"].is_u64());
}

#[test]
fn a_dvf_blob_with_its_learned_reward_acts_on_goals_with_it() {
    let blob = blob_with(Source::Dvf(dvf_source()), true);
    let goal = format!(r#"{{"observation": {OBS}, "goal": [0.1, 0.0, 0.1], "seed": 5}}"#);
    let task = format!(r#"{{"observation": {OBS}, "task": "A"}}"#);
    let answers = act_bytes(
        &blob,
        "learned",
        &["--reward", "learned"],
        format!("{goal}\n{task}\n").as_bytes(),
    );
    let model = Model::from_bytes(&blob).unwrap();
    let obs = [0.02, -0.03, 0.12, 0.1, 0.0, -0.2];
    let want = with_controller(&model, DvfReward::Learned, |c| {
        Ok(c.act(&obs, Objective::Goal(&[0.1, 0.0, 0.1]), 5)?)
    })
    .unwrap();
    assert_eq!(answers[0]["index"], want.index, "{}", answers[0]);
    assert_eq!(answers[0]["value"].as_f64().unwrap() as f32, want.value);
    // The reward is learned for goals; a task is valued by regions, which it does not know.
    assert!(answers[1]["error"].is_string(), "{}", answers[1]);

    // Without the network the controller does not start, and says how to get one.
    let path = std::env::temp_dir().join(format!(
        "microvalue-act-{}-no-reward.mvb",
        std::process::id()
    ));
    std::fs::write(&path, blob_with(Source::Dvf(dvf_source()), false)).unwrap();
    let refused = Command::new(env!("CARGO_BIN_EXE_microvalue"))
        .args(["act", "--reward", "learned", "--model"])
        .arg(&path)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    std::fs::remove_file(&path).unwrap();
    assert!(!refused.status.success());
    let said = String::from_utf8_lossy(&refused.stderr);
    assert!(
        said.contains("export the DVF with --learned-reward"),
        "{said}"
    );
}

#[test]
fn protocol_abuse_gets_one_error_line_each_and_a_valid_request_is_still_answered() {
    let blob = blob(Source::Wvf(wvf_source(true)));
    let valid = format!(r#"{{"observation": {OBS}, "task": "A|B"}}"#);
    let mut input = Vec::new();
    input.extend_from_slice(b"{\"observation\":[0,0,0.15,0,0,0],\"task\":\"\xff\"}\n");
    input.extend_from_slice(b"\n");
    input.extend_from_slice(b"   \r\n");
    // Two bytes over the 1 MiB bound.
    input.extend(std::iter::repeat_n(b'x', (1 << 20) + 2));
    input.push(b'\n');
    input.extend_from_slice(b"{\"observation\": [1, 2, 3, 4, 5, 6, 7], \"task\": \"A\"}\n");
    input.extend_from_slice(b"{\"observation\": [1, 2,\n");
    input.extend_from_slice(b"{\"observation\": [1e39, 0, 0, 0, 0, 0], \"task\": \"A\"}\n");
    input.extend_from_slice(valid.as_bytes());
    input.push(b'\n');
    let answers = act_bytes(&blob, "abuse", &[], &input);
    assert_eq!(answers.len(), 8, "one answer per line: {answers:?}");
    let error = |i: usize| answers[i]["error"].as_str().unwrap_or_default().to_string();
    assert!(error(0).contains("not UTF-8"), "{}", error(0));
    assert!(error(1).contains("empty line"), "{}", error(1));
    assert!(error(2).contains("empty line"), "{}", error(2));
    assert!(error(3).contains("1048578 bytes"), "{}", error(3));
    assert!(
        error(3).len() < 200,
        "the error does not echo the line: {}",
        error(3)
    );
    assert_eq!(error(4), "the observation has 7 numbers, the model needs 6");
    assert!(error(5).starts_with("not a request"), "{}", error(5));
    assert!(
        error(6).contains("number out of range"),
        "1e39 overflows f32: {}",
        answers[6]
    );
    assert!(
        answers[7]["index"].is_u64(),
        "the valid request is answered: {}",
        answers[7]
    );
}
