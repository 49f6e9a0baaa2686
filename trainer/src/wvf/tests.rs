//! End-to-end tests of the WVF learners on the kinematic point world.
use std::path::PathBuf;

use microvalue_model::widths::fixed;
use microvalue_runtime::task::TaskExpr;

use super::synthetic;
use super::*;
use crate::training::RunSpec;
use microvalue_model::checkpoint::Checkpoint;
use microvalue_model::wvf::WvfPolicy;

fn spec(out: PathBuf, steps: u64) -> RunSpec {
    RunSpec {
        kind: String::new(),
        config: serde_json::Value::Null,
        dataset: DatasetInfo::of(&synthetic::dataset(1, false, 0)),
        steps,
        checkpoint_every: 1000,
        out,
        resume: false,
        progress: false,
        stop_after: None,
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("microvalue-wvf-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn small(algo: Algo) -> WvfConfig {
    WvfConfig {
        batch: 64,
        ..WvfConfig::new(algo)
    }
}

fn reach_success_in_the_point_world(algo: Algo) -> f32 {
    let data = synthetic::dataset(300, false, 1);
    let dir = temp_dir(&format!("reach-{algo}"));
    let config = WvfConfig {
        batch: 128,
        target_every: 200,
        ..WvfConfig::new(algo)
    };
    train(&data, &config, spec(dir.clone(), 3000)).unwrap();
    let mut policy = WvfPolicy::load(&dir, 0).unwrap();
    let success = synthetic::reach_success(200, 99, |obs, goal| {
        fixed(&policy.act_goal(obs, goal).unwrap())
    });
    std::fs::remove_dir_all(&dir).unwrap();
    success
}

// The noisy behaviour itself succeeds in about half of these episodes; a learned
// greedy policy in this deterministic world should almost never fail.
#[test]
fn offline_dqn_learns_to_reach_in_the_point_world() {
    let success = reach_success_in_the_point_world(Algo::Dqn);
    assert!(success >= 0.9, "dqn: success {success}");
}

#[test]
fn discrete_bcq_learns_to_reach_in_the_point_world() {
    let success = reach_success_in_the_point_world(Algo::Bcq);
    assert!(success >= 0.9, "bcq: success {success}");
}

#[test]
fn regions_heads_compose_into_new_tasks_without_retraining() {
    let data = synthetic::dataset(600, true, 2);
    let dir = temp_dir("regions");
    let config = WvfConfig {
        batch: 128,
        target_every: 200,
        ..WvfConfig::new(Algo::Bcq)
    };
    train(&data, &config, spec(dir.clone(), 4000)).unwrap();
    let mut policy = WvfPolicy::load(&dir, 0).unwrap();
    assert_eq!(policy.info().heads.len(), 6);
    let tasks = [
        ("A", vec![0]),
        ("A|B", vec![0, 1]),
        ("{A,B}&{B,C}", vec![1]),
        ("!A", vec![1, 2, 3]),
        ("(A|B)&!C", vec![0, 1]),
    ];
    let rates: Vec<(&str, f32)> = tasks
        .iter()
        .map(|(text, accepted)| {
            let task: TaskExpr = text.parse().unwrap();
            let success = synthetic::regions_success(100, 7, accepted, |obs| {
                fixed(&policy.act_task(obs, &task).unwrap())
            });
            (*text, success)
        })
        .collect();
    // Measured with discrete BCQ: 0.83 to 0.99 over 100 episodes (95% Wilson half-width about
    // 0.07 at 0.83); a composition that picked the wrong regions would fall far below 0.75.
    assert!(rates.iter().all(|&(_, s)| s >= 0.75), "success: {rates:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

fn final_weights(dir: &std::path::Path) -> Vec<(String, Vec<f32>)> {
    let ckpt = Checkpoint::load(dir).unwrap();
    let names: Vec<String> = ckpt.weights.names().map(String::from).collect();
    let mut out = Vec::new();
    for name in names {
        let net = name.split('.').next().unwrap().to_string();
        if out.iter().any(|(n, _): &(String, Vec<f32>)| *n == net) {
            continue;
        }
        let dense = ckpt.weights.network(&net).unwrap();
        out.push((
            net,
            dense
                .layers
                .iter()
                .flat_map(|l| l.weight.iter().chain(&l.bias).copied())
                .collect(),
        ));
    }
    out
}

#[test]
fn a_stopped_run_resumed_gives_the_same_weights_as_an_uninterrupted_one() {
    let data = synthetic::dataset(40, false, 3);
    for algo in [Algo::Bcq, Algo::Cbcq] {
        let config = small(algo);
        let straight = temp_dir(&format!("straight-{algo}"));
        let mut run = spec(straight.clone(), 30);
        run.checkpoint_every = 10;
        train(&data, &config, run.clone()).unwrap();

        let resumed = temp_dir(&format!("resumed-{algo}"));
        let mut first = spec(resumed.clone(), 30);
        first.checkpoint_every = 10;
        first.stop_after = Some(15);
        train(&data, &config, first.clone()).unwrap();
        assert_eq!(Checkpoint::read_manifest(&resumed).unwrap().step, 10);
        let mut second = first;
        second.stop_after = None;
        second.resume = true;
        let report = train(&data, &config, second).unwrap();
        assert_eq!(report.manifest.step, 30);
        assert_eq!(report.steps_run, 20);
        assert_eq!(final_weights(&straight), final_weights(&resumed), "{algo}");
        std::fs::remove_dir_all(&straight).unwrap();
        std::fs::remove_dir_all(&resumed).unwrap();
    }
}

#[test]
fn the_same_seed_gives_the_same_weights_and_another_seed_does_not() {
    let data = synthetic::dataset(40, true, 4);
    let run = |seed: u64, name: &str| {
        let dir = temp_dir(name);
        let config = WvfConfig {
            seed,
            ..small(Algo::Dqn)
        };
        train(&data, &config, spec(dir.clone(), 20)).unwrap();
        let w = final_weights(&dir);
        std::fs::remove_dir_all(&dir).unwrap();
        w
    };
    let a = run(5, "seed-a");
    assert_eq!(a, run(5, "seed-b"));
    assert_ne!(a, run(6, "seed-c"));
}

#[test]
fn resume_refuses_another_configuration_and_a_fresh_run_refuses_an_occupied_directory() {
    let data = synthetic::dataset(20, false, 5);
    let dir = temp_dir("mismatch");
    train(&data, &small(Algo::Dqn), spec(dir.clone(), 5)).unwrap();
    let err = train(&data, &small(Algo::Dqn), spec(dir.clone(), 10)).unwrap_err();
    assert!(matches!(err, TrainerError::BadConfig(_)), "{err}");
    let mut resume = spec(dir.clone(), 10);
    resume.resume = true;
    let other = WvfConfig {
        lr: 5e-4,
        ..small(Algo::Dqn)
    };
    let err = train(&data, &other, resume.clone()).unwrap_err();
    assert!(matches!(err, TrainerError::ResumeMismatch { .. }), "{err}");
    let other_data = synthetic::dataset(21, false, 5);
    let err = train(&other_data, &small(Algo::Dqn), resume).unwrap_err();
    assert!(matches!(err, TrainerError::ResumeMismatch { .. }), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn continuous_bcq_acts_inside_the_action_box_for_goals_and_tasks() {
    let data = synthetic::dataset(40, true, 6);
    let dir = temp_dir("cbcq-act");
    train(&data, &small(Algo::Cbcq), spec(dir.clone(), 10)).unwrap();
    let mut policy = WvfPolicy::load(&dir, 1).unwrap();
    let obs = synthetic::observation([0.0, 0.0, 0.15], [0.0; 3]);
    let a = policy.act_task(&obs, &"!B".parse().unwrap()).unwrap();
    assert!(a.iter().all(|v| (-1.0..=1.0).contains(v)), "{a:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_dataset_without_terminal_states_is_refused() {
    let mut data = synthetic::dataset(5, false, 7);
    for e in &mut data.episodes {
        e.terminated = false;
    }
    let err = WvfData::new(&data, 0.98).unwrap_err();
    assert!(err.to_string().contains("goal buffer is empty"), "{err}");
}

#[test]
fn a_vector_of_the_wrong_width_is_refused_where_it_lies() {
    let mut data = synthetic::dataset(5, false, 7);
    data.episodes[2].steps[1].achieved_goal.pop();
    let err = WvfData::new(&data, 0.98).unwrap_err();
    assert!(err.to_string().contains("episode 2 step 1"), "{err}");
}

#[test]
fn the_learning_rate_decays_harmonically_and_old_configs_keep_a_constant_one() {
    let config = WvfConfig::new(Algo::Bcq);
    assert_eq!(config.learning_rate(0), config.lr);
    assert_eq!(config.learning_rate(config.lr_decay_steps), config.lr / 2.0);
    assert_eq!(
        config.learning_rate(2 * config.lr_decay_steps),
        config.lr / 3.0
    );
    // A manifest written before the field existed trained with a constant rate.
    let mut old = serde_json::to_value(&config).unwrap();
    old.as_object_mut().unwrap().remove("lr_decay_steps");
    let old: WvfConfig = serde_json::from_value(old).unwrap();
    assert_eq!(old.lr_decay_steps, 0);
    assert_eq!(old.learning_rate(50_000), config.lr);
}

/// [`final_weights`] of the checkpoint in `dir`, networks by name, with every weight matrix
/// rounded to the int8 grid.
fn rounded_float_weights(dir: &std::path::Path) -> Vec<(String, Vec<f32>)> {
    let ckpt = Checkpoint::load(dir).unwrap();
    ["behaviour", "q"]
        .iter()
        .map(|net| {
            let dense = ckpt.weights.network(net).unwrap();
            let values = dense
                .layers
                .iter()
                .flat_map(|l| {
                    let grid = microvalue_model::int8_grid::round_to_grid(&l.weight, l.inputs, 8);
                    grid.into_iter().chain(l.bias.iter().copied())
                })
                .collect();
            (net.to_string(), values)
        })
        .collect()
}

/// The weights of the checkpoint in `dir` that are off the int8 grid.
fn off_grid_weights(dir: &std::path::Path) -> usize {
    let ckpt = Checkpoint::load(dir).unwrap();
    ["q", "behaviour"]
        .iter()
        .filter_map(|net| ckpt.weights.network(net).ok())
        .flat_map(|dense| dense.layers)
        .map(|l| crate::weight_grid::off_grid(&l.weight, l.inputs))
        .sum()
}

#[test]
fn int8_steps_leave_the_checkpoint_on_the_grid_and_resume_through_it() {
    let data = synthetic::dataset(40, true, 8);
    let config = WvfConfig {
        int8_steps: 10,
        ..small(Algo::Bcq)
    };
    let float = temp_dir("int8-float");
    train(&data, &small(Algo::Bcq), spec(float.clone(), 30)).unwrap();
    assert!(
        off_grid_weights(&float) > 1000,
        "float weights are not on the grid"
    );

    let straight = temp_dir("int8-straight");
    train(&data, &config, spec(straight.clone(), 30)).unwrap();
    assert_eq!(off_grid_weights(&straight), 0);
    // Both runs are the same for 20 steps; trained on the grid for the last 10, not the float
    // run's weights rounded at the end.
    let mut on_grid = final_weights(&straight);
    on_grid.sort_by(|a, b| a.0.cmp(&b.0));
    assert_ne!(rounded_float_weights(&float), on_grid);

    // Killed in the int8 phase and resumed: the uninterrupted run's weights.
    let resumed = temp_dir("int8-resumed");
    let mut first = spec(resumed.clone(), 30);
    first.checkpoint_every = 25;
    first.stop_after = Some(27);
    train(&data, &config, first.clone()).unwrap();
    assert_eq!(
        off_grid_weights(&resumed),
        0,
        "step 25 is in the int8 phase"
    );
    first.stop_after = None;
    first.resume = true;
    train(&data, &config, first).unwrap();
    assert_eq!(final_weights(&straight), final_weights(&resumed));
    for dir in [float, straight, resumed] {
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn int8_steps_beyond_the_run_or_for_continuous_bcq_are_refused() {
    let data = synthetic::dataset(10, false, 9);
    let dir = temp_dir("int8-refused");
    let too_many = WvfConfig {
        int8_steps: 11,
        ..small(Algo::Dqn)
    };
    let err = train(&data, &too_many, spec(dir.clone(), 10)).unwrap_err();
    assert!(
        err.to_string().contains("more than the run's 10 steps"),
        "{err}"
    );
    let cbcq = WvfConfig {
        int8_steps: 5,
        ..small(Algo::Cbcq)
    };
    let err = train(&data, &cbcq, spec(dir.clone(), 10)).unwrap_err();
    assert!(err.to_string().contains("no int8 blob form"), "{err}");
    assert!(!dir.exists(), "nothing written");
}

#[test]
fn a_float_config_serialises_as_before_the_int8_steps_existed() {
    let config = serde_json::to_value(WvfConfig::new(Algo::Bcq)).unwrap();
    assert!(config.get("int8_steps").is_none(), "{config}");
    let int8 = serde_json::to_value(WvfConfig {
        int8_steps: 3,
        ..WvfConfig::new(Algo::Bcq)
    })
    .unwrap();
    assert_eq!(int8["int8_steps"], 3);
}
