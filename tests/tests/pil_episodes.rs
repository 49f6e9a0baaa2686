//! Whole episodes with the firmware in the loop choose exactly the actions
//! of the in-process server (the same `wire::Server`) and of
//! `model_controller` (the runtime's controller called directly) for the
//! same blob, observations and seeds, so success rates match exactly. The
//! blobs carry real controllers: the hand-built reacher WVF, a random
//! regions4 WVF of the default shape (width 64, 8 goals, BCQ behaviour,
//! int8 weights) and a random DVF of the device shape (hidden 24, N = K = 2),
//! whose observation history the device keeps across steps and forgets at
//! each episode's reset.
use microvalue_cli::pil::link::Link;
use microvalue_cli::pil::policy::{InProcessPolicy, PilPolicy};
use microvalue_cli::policies::blob::{evaluate_blob, BlobPolicy, EvalSeeds};
use microvalue_export::acting::with_controller;
use microvalue_runtime::control::DvfReward;
use microvalue_runtime::Model;
use microvalue_sim::collect::play_episode;
use microvalue_sim::env::{EnvConfig, ReachEnv};
use microvalue_sim::policy::{Policy, TaskSpec};
use microvalue_sim::scenario::Scenario;
use microvalue_tests::controller_blobs::{dvf_blob, random_dvf, DvfActing, Mode, WvfTwin};
use microvalue_tests::pil::{blob_file, reacher_blob, reacher_blob_file, serve, test_settings};
use microvalue_trainer::dvf::device::DEVICE;

const SEED: u64 = 11;

/// Every action of every episode, and whether each succeeded.
type Played = (Vec<Vec<[u32; 3]>>, Vec<bool>);

fn play(
    controller: &mut dyn Policy,
    scenario: &Scenario,
    task: &TaskSpec,
    episodes: u64,
) -> Played {
    let mut env = ReachEnv::new(EnvConfig::default(), scenario.clone());
    if let TaskSpec::Regions { task, .. } = task {
        env.set_task(Some((**task).clone()));
    }
    let (mut actions, mut successes) = (Vec::new(), Vec::new());
    for index in 0..episodes {
        let mut episode = Vec::new();
        let last = play_episode(&mut env, controller, task, SEED, index, |_, a, _| {
            episode.push(a.map(f32::to_bits))
        });
        actions.push(episode);
        successes.push(last.info.is_success);
    }
    (actions, successes)
}

fn regions_task(scenario: &Scenario, text: &str) -> TaskSpec {
    TaskSpec::Regions {
        regions: scenario.region_list().to_vec(),
        task: Box::new(text.parse().unwrap()),
    }
}

/// Plays `episodes` episodes on the firmware serving the blob file `file`
/// (whose bytes are `blob`), in process and with the runtime controller
/// called directly; asserts all three chose the same actions, that the
/// firmware answered every step, and that
/// `evaluate_blob` (`microvalue eval --model`) counts the same successes.
/// Returns the firmware's episodes and instructions per step.
fn assert_identical(
    file: &std::path::Path,
    blob: &[u8],
    scenario: &Scenario,
    task: &TaskSpec,
    episodes: u64,
) -> (Played, Vec<u32>) {
    let transport = serve(file);
    let mut pil = PilPolicy::new(
        Link::new(Box::new(transport), test_settings()),
        DvfReward::Dense,
    );
    let device = play(&mut pil, scenario, task, episodes);
    let record = pil.record();
    assert_eq!(record.error, None);
    let steps: usize = device.0.iter().map(Vec::len).sum();
    assert_eq!(record.instructions.len(), steps);

    let mut host = InProcessPolicy::new(blob.to_vec(), DvfReward::Dense).unwrap();
    assert_eq!(play(&mut host, scenario, task, episodes), device);

    let model = Model::from_bytes(blob).unwrap();
    let direct = with_controller(&model, DvfReward::Dense, |inner| {
        let mut controller = BlobPolicy::new(inner);
        let played = play(&mut controller, scenario, task, episodes);
        assert_eq!(controller.first_error, None);
        Ok(played)
    })
    .unwrap();
    assert_eq!(direct, device);

    let config = EnvConfig::default();
    let seeds = EvalSeeds {
        episodes: SEED,
        controller: 0,
    };
    let outcomes = evaluate_blob(
        blob,
        DvfReward::Dense,
        &config,
        scenario,
        task,
        episodes,
        seeds,
    );
    let successes: Vec<bool> = outcomes.unwrap().iter().map(|o| o.success).collect();
    assert_eq!(successes, device.1);
    (device, record.instructions.clone())
}

#[test]
fn the_reacher_wvf_reaches_goals_with_identical_actions_on_the_firmware() {
    let ((actions, successes), instructions) = assert_identical(
        reacher_blob_file(),
        &reacher_blob(),
        &Scenario::Reach,
        &TaskSpec::Reach,
        8,
    );
    assert!(actions.iter().map(Vec::len).sum::<usize>() > 8);
    // The hand-built reacher reaches most goals: the episodes are real.
    assert!(
        successes.iter().filter(|&&s| s).count() >= 2,
        "{successes:?}"
    );
    // Two small dense layers and the arg-max: thousands of instructions.
    assert!(instructions.iter().all(|&n| (200..20_000).contains(&n)));
}

#[test]
fn a_regions_wvf_with_bcq_acts_identically_on_the_firmware() {
    let blob = WvfTwin::regions(5, &[64, 64], Some(0.3)).blob(Mode::W8);
    let file = blob_file("wvf64-w8", &blob);
    let scenario = Scenario::regions4(0);
    let task = regions_task(&scenario, "(A|B)&!C");
    let (_, instructions) = assert_identical(&file, &blob, &scenario, &task, 4);
    // Eight passes of a 12 -> 64 -> 64 -> 162 network (about 0.1 M
    // instructions each), the behaviour network and the task algebra: about
    // 1 M (measure-controllers.sh has the exact counts).
    let plausible = |n: &u32| (700_000..1_500_000).contains(n);
    assert!(instructions.iter().all(plausible), "{instructions:?}");
}

#[test]
fn a_device_shaped_dvf_keeps_and_resets_its_history_on_the_firmware() {
    let acting = DvfActing {
        steps: DEVICE.sampling_steps,
        samples: DEVICE.samples as u8,
        behaviour_goals: DEVICE.behaviour_goals as u8,
        explore: 0.0,
    };
    let blob = dvf_blob(&random_dvf(3, DEVICE.shape, 16), acting, Mode::F32);
    let file = blob_file("dvf24-f32", &blob);
    let scenario = Scenario::regions4(0);
    let task = regions_task(&scenario, "A");
    let ((actions, _), instructions) = assert_identical(&file, &blob, &scenario, &task, 3);
    assert!(actions.iter().all(|e| !e.is_empty()));
    // One goal, 27 actions x N x K = 108 denoiser passes: millions.
    assert!(
        instructions
            .iter()
            .all(|&n| (500_000..6_700_000).contains(&n)),
        "{instructions:?}"
    );
}
