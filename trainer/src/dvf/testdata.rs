//! Small hand-made datasets for the DVF tests (no simulator).
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use microvalue_model::dataset::{Dataset, DatasetMeta, Dimensions, Episode, Step};

fn meta(scenario: &str) -> DatasetMeta {
    DatasetMeta {
        scenario: scenario.into(),
        behaviour: "test".into(),
        seed: 0,
        dimensions: Dimensions {
            state: Vec::new(),
            ..Dimensions::panda()
        },
        goal_in_observation: Some(vec![0, 1, 2]),
        action_table: vec![vec![0.0; 3]],
        regions: vec![],
        goal_range: (vec![-0.15, -0.15, 0.0], vec![0.15, 0.15, 0.3]),
        success_distance: 0.05,
        max_episode_steps: 50,
        goal_step: 0.05,
    }
}

fn step(position: [f32; 3], action: [f32; 3], next: [f32; 3]) -> Step {
    Step {
        observation: vec![position[0], position[1], position[2], 0.0, 0.0, 0.0],
        state: Vec::new(),
        action: action.to_vec(),
        action_index: 0,
        reward: -1.0,
        achieved_goal: next.to_vec(),
    }
}

/// Episodes that move 1 cm along x per step, one per `(length, terminated)`.
pub fn line_dataset(episodes: &[(usize, bool)]) -> Dataset {
    let episodes = episodes
        .iter()
        .enumerate()
        .map(|(e, &(n, terminated))| {
            let at = |t: usize| [-0.1 + 0.01 * t as f32, 0.02 * e as f32, 0.1];
            Episode {
                desired_goal: at(n).to_vec(),
                steps: (0..n)
                    .map(|t| step(at(t), [0.2, 0.0, 0.0], at(t + 1)))
                    .collect(),
                final_observation: vec![at(n)[0], at(n)[1], at(n)[2], 0.0, 0.0, 0.0],
                final_state: Vec::new(),
                terminated,
                truncated: !terminated,
                region_entered: None,
            }
        })
        .collect();
    Dataset {
        meta: meta("line"),
        episodes,
    }
}

/// A kinematic point reach: the point moves `0.05 * a` per step inside the goal range; the
/// behaviour heads for the episode's goal with Gaussian action noise of standard deviation
/// `noise`; success within 5 cm ends an episode, 50 steps truncate it.
pub fn point_reach_dataset(episodes: usize, noise: f32, seed: u64) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let uniform = |rng: &mut ChaCha8Rng| {
        [
            rng.random_range(-0.15..0.15f32),
            rng.random_range(-0.15..0.15f32),
            rng.random_range(0.0..0.3f32),
        ]
    };
    let episodes = (0..episodes)
        .map(|_| {
            let goal = uniform(&mut rng);
            let mut p = uniform(&mut rng);
            let mut steps = Vec::new();
            let mut terminated = false;
            while steps.len() < 50 {
                let action: [f32; 3] = std::array::from_fn(|i| {
                    let greedy = ((goal[i] - p[i]) / 0.05).clamp(-1.0, 1.0);
                    let n: f32 = rng.sample(rand_distr::StandardNormal);
                    (greedy + noise * n).clamp(-1.0, 1.0)
                });
                let next: [f32; 3] = std::array::from_fn(|i| p[i] + 0.05 * action[i]);
                let d = (0..3)
                    .map(|i| (next[i] - goal[i]).powi(2))
                    .sum::<f32>()
                    .sqrt();
                let mut s = step(p, action, next);
                s.reward = if d < 0.05 { 0.0 } else { -1.0 };
                steps.push(s);
                p = next;
                if d < 0.05 {
                    terminated = true;
                    break;
                }
            }
            Episode {
                desired_goal: goal.to_vec(),
                steps,
                final_observation: vec![p[0], p[1], p[2], 0.0, 0.0, 0.0],
                final_state: Vec::new(),
                terminated,
                truncated: !terminated,
                region_entered: None,
            }
        })
        .collect();
    Dataset {
        meta: meta("point-reach"),
        episodes,
    }
}

pub use crate::backend::training_device;
