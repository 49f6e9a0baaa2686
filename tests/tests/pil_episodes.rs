//! Whole episodes with the firmware in the loop choose exactly the actions
//! of the in-process runtime for the same blob, observations and seeds, so
//! success rates match exactly.
use microvalue_sim::collect::play_episode;
use microvalue_sim::controller::{Controller, TaskSpec};
use microvalue_sim::env::{Action, EnvConfig, ReachEnv};
use microvalue_sim::pil::controller::{InProcessController, PilController};
use microvalue_sim::pil::firmware::start_qemu;
use microvalue_sim::pil::link::Link;
use microvalue_sim::scenario::Scenario;
use microvalue_tests::pil::{reacher_blob, reacher_firmware, test_settings};

const EPISODES: u64 = 8;
const SEED: u64 = 11;

/// Every action of every episode, and whether each succeeded.
fn play(controller: &mut dyn Controller) -> (Vec<Vec<Action>>, Vec<bool>) {
    let mut env = ReachEnv::new(EnvConfig::default(), Scenario::Reach);
    let (mut actions, mut successes) = (Vec::new(), Vec::new());
    for index in 0..EPISODES {
        let mut episode = Vec::new();
        let last = play_episode(
            &mut env,
            controller,
            &TaskSpec::Reach,
            SEED,
            index,
            |_, a, _| episode.push(a),
        );
        actions.push(episode);
        successes.push(last.info.is_success);
    }
    (actions, successes)
}

#[test]
fn firmware_and_in_process_actions_are_identical_over_whole_episodes() {
    let transport = start_qemu(reacher_firmware()).expect("qemu starts");
    let mut pil = PilController::new(Link::new(Box::new(transport), test_settings()));
    let mut host = InProcessController::new(reacher_blob()).unwrap();
    let (device_actions, device_success) = play(&mut pil);
    let (host_actions, host_success) = play(&mut host);
    let record = pil.record();
    assert_eq!(record.error, None);
    let steps: usize = device_actions.iter().map(Vec::len).sum();
    assert_eq!(record.instructions.len(), steps);
    assert!(steps > EPISODES as usize, "{steps} steps");
    let bits = |actions: &[Vec<Action>]| -> Vec<Vec<[u32; 3]>> {
        let bits = |a: &Action| a.map(f32::to_bits);
        actions
            .iter()
            .map(|e| e.iter().map(bits).collect())
            .collect()
    };
    assert_eq!(bits(&device_actions), bits(&host_actions));
    assert_eq!(device_success, host_success);
    // The hand-built reacher reaches most goals: the episodes are real.
    assert!(
        device_success.iter().filter(|&&s| s).count() >= 2,
        "{device_success:?}"
    );
}
