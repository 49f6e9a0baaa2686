//! Data collection: run a behaviour policy for many episodes into a dataset.
//!
//! Episode `i` is simulated from seeds derived from `(seed, i)` alone, so the
//! dataset is the same whatever the number of threads.
use microvalue_model::dataset::{self, Dataset, DatasetMeta, Dimensions, Episode};
use microvalue_runtime::task::TaskExpr;
use rayon::prelude::*;

use crate::env::{self, Action, EnvConfig, Observation, ReachEnv};
use crate::policy::{self, Policy, TaskSpec};
use crate::scenario::{self, Scenario};

/// The seeds of episode `index` of a run seeded `seed`: one for the environment,
/// one for the controller (SplitMix64 of the pair, so nearby seeds decorrelate).
pub fn episode_seeds(seed: u64, index: u64) -> (u64, u64) {
    let base = splitmix64(seed ^ splitmix64(index));
    (splitmix64(base), splitmix64(base ^ 0x5851_f42d_4c95_7f2d))
}

fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The task a behaviour is given in `scenario` during collection: reach its goal,
/// or (multi-goal) enter any region; behaviours aim at the episode's desired goal.
pub fn collection_task(scenario: &Scenario) -> TaskSpec {
    match scenario {
        Scenario::Reach => TaskSpec::Reach,
        Scenario::Regions(regions) => {
            let names: Vec<String> = regions.iter().map(|r| r.name.to_string()).collect();
            TaskSpec::Regions {
                regions: regions.clone(),
                // At most 26 names and 25 `|`: within TaskExpr's capacity.
                task: Box::new(TaskExpr::parse(&names.join("|")).expect("region names parse")),
            }
        }
    }
}

/// Plays one episode of `controller` under `task` with the seeds of episode `index`,
/// calling `record(observation, action, step)` after every action; returns the last step.
pub fn play_episode(
    env: &mut ReachEnv,
    controller: &mut dyn Policy,
    task: &TaskSpec,
    seed: u64,
    index: u64,
    mut record: impl FnMut(&Observation, Action, &env::Step),
) -> env::Step {
    let (env_seed, controller_seed) = episode_seeds(seed, index);
    let mut obs = env.reset(env_seed);
    controller.reset(controller_seed);
    loop {
        let action = controller.act(&obs, task);
        let step = env.step(action);
        record(&obs, action, &step);
        if step.terminated || step.truncated {
            return step;
        }
        obs = step.observation;
    }
}

/// Runs one episode of `controller` from the seeds of episode `index`, recording it.
pub fn run_episode(
    env: &mut ReachEnv,
    controller: &mut dyn Policy,
    task: &TaskSpec,
    seed: u64,
    index: u64,
) -> Episode {
    let success_distance = env.config().success_distance;
    let mut steps = Vec::with_capacity(env.config().max_episode_steps as usize);
    let last = play_episode(env, controller, task, seed, index, |obs, action, step| {
        let action = env::executed_action(action);
        steps.push(dataset::Step {
            observation: obs.observation.to_vec(),
            state: simulator_state(obs),
            action: action.to_vec(),
            action_index: u16::from(policy::nearest_table_index(&action)),
            reward: goal_reward(
                success_distance,
                &step.observation.achieved_goal,
                &obs.desired_goal,
            ),
            achieved_goal: step.observation.achieved_goal.to_vec(),
        });
    });
    let obs = last.observation;
    Episode {
        desired_goal: obs.desired_goal.to_vec(),
        steps,
        final_observation: obs.observation.to_vec(),
        final_state: simulator_state(&obs),
        terminated: last.terminated,
        truncated: last.truncated,
        region_entered: last.info.region_entered,
    }
}

/// The state `Dimensions::panda` describes: joint angles, then joint rates.
fn simulator_state(obs: &Observation) -> Vec<f32> {
    [obs.joint_positions, obs.joint_velocities].concat()
}

/// The dataset's reward: sparse, for the episode's desired goal (FORMAT.md).
fn goal_reward(success_distance: f32, achieved: &[f32; 3], desired: &[f32; 3]) -> f32 {
    if scenario::distance(achieved, desired) < success_distance {
        0.0
    } else {
        -1.0
    }
}

/// Collects `episodes` episodes of the controller `make_controller` builds, in
/// parallel over rayon's threads, calling `progress` after each episode.
pub fn collect<C, F>(
    config: &EnvConfig,
    scenario: &Scenario,
    behaviour: &str,
    make_controller: F,
    episodes: u64,
    seed: u64,
    progress: &(dyn Fn() + Sync),
) -> Dataset
where
    C: Policy,
    F: Fn() -> C + Sync,
{
    let task = collection_task(scenario);
    let episodes = (0..episodes)
        .into_par_iter()
        .map_init(
            || {
                (
                    ReachEnv::new(config.clone(), scenario.clone()),
                    make_controller(),
                )
            },
            |(env, controller), index| {
                let episode = run_episode(env, controller, &task, seed, index);
                progress();
                episode
            },
        )
        .collect();
    Dataset {
        meta: DatasetMeta {
            scenario: scenario.name(),
            behaviour: behaviour.to_owned(),
            seed,
            dimensions: Dimensions::panda(),
            goal_in_observation: Some(vec![0, 1, 2]),
            action_table: policy::action_table()
                .iter()
                .map(|row| row.to_vec())
                .collect(),
            regions: scenario.region_list().to_vec(),
            goal_range: (scenario::GOAL_MIN.to_vec(), scenario::GOAL_MAX.to_vec()),
            success_distance: config.success_distance,
            max_episode_steps: config.max_episode_steps,
            goal_step: config.action_scale,
        },
        episodes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::{NoisyReacher, NoisyReacherSettings};

    fn small(threads: usize, scenario: &Scenario) -> Dataset {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            collect(
                &EnvConfig::default(),
                scenario,
                "noisy",
                || NoisyReacher::new(NoisyReacherSettings::default()),
                6,
                11,
                &|| {},
            )
        })
    }

    #[test]
    fn output_is_identical_for_any_thread_count() {
        let scenario = Scenario::regions4(0);
        let one = small(1, &scenario);
        assert_eq!(one.to_bytes(), small(3, &scenario).to_bytes());
        assert_eq!(one.episodes.len(), 6);
    }

    #[test]
    fn episodes_are_consistent_records() {
        let data = small(2, &Scenario::Reach);
        let table = policy::action_table();
        for e in &data.episodes {
            assert!(e.terminated != e.truncated);
            assert!(e.steps.len() <= 50);
            for (t, s) in e.steps.iter().enumerate() {
                // The noisy behaviour executes table entries exactly.
                assert_eq!(s.action, table[usize::from(s.action_index)]);
                let next = e
                    .steps
                    .get(t + 1)
                    .map_or(&e.final_observation, |n| &n.observation);
                assert_eq!(s.achieved_goal, next[..3]);
                let last = t + 1 == e.steps.len();
                assert_eq!(s.reward == 0.0, last && e.terminated);
            }
        }
    }

    #[test]
    fn episode_seeds_differ() {
        let mut seen = std::collections::HashSet::new();
        for seed in 0..20 {
            for index in 0..20 {
                assert!(seen.insert(episode_seeds(seed, index)));
            }
        }
    }
}
