//! Test support: datasets from a kinematic point world (the tool moves exactly `0.05 a` per
//! step inside the goal range), with the dataset format's conventions, and an evaluator for
//! policies in the same world. Small and fast, so the learners can be tested end to end
//! without the simulator.
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use microvalue_model::dataset::{Dataset, DatasetMeta, Dimensions, Episode, Region, Step};
use microvalue_model::widths::{fixed, GOAL_DIM, OBS_DIM};
use microvalue_model::wvf::inputs::distance;

const RANGE: ([f32; 3], [f32; 3]) = ([-0.15, -0.15, 0.0], [0.15, 0.15, 0.3]);
const SCALE: f32 = 0.05;
const DT: f32 = 0.04;
const STEPS: usize = 50;

pub(crate) fn action_table() -> Vec<[f32; 3]> {
    microvalue_runtime::format::GRID_ACTIONS.to_vec()
}

pub(crate) fn regions() -> Vec<Region> {
    let centres = [
        [-0.1, -0.1, 0.1],
        [0.1, -0.1, 0.2],
        [-0.1, 0.1, 0.2],
        [0.1, 0.1, 0.1],
    ];
    centres
        .iter()
        .zip(['A', 'B', 'C', 'D'])
        .map(|(c, name)| Region {
            name,
            centre: c.to_vec(),
            radius: 0.05,
        })
        .collect()
}

fn random_point(rng: &mut impl Rng) -> [f32; 3] {
    std::array::from_fn(|d| rng.random_range(RANGE.0[d]..=RANGE.1[d]))
}

pub(crate) fn observation(pos: [f32; 3], vel: [f32; 3]) -> [f32; OBS_DIM] {
    [pos[0], pos[1], pos[2], vel[0], vel[1], vel[2]]
}

/// Moves by `0.05 a`, clipped to the goal range; returns the new position and velocity.
pub(crate) fn step(pos: [f32; 3], action: [f32; 3]) -> ([f32; 3], [f32; 3]) {
    let next: [f32; 3] = std::array::from_fn(|d| {
        (pos[d] + SCALE * action[d].clamp(-1.0, 1.0)).clamp(RANGE.0[d], RANGE.1[d])
    });
    (next, std::array::from_fn(|d| (next[d] - pos[d]) / DT))
}

fn nearest_index(table: &[[f32; 3]], a: [f32; 3]) -> u16 {
    let d = |t: &[f32; 3]| (0..3).map(|i| (t[i] - a[i]).powi(2)).sum::<f32>();
    (0..table.len())
        .min_by(|&i, &j| d(&table[i]).total_cmp(&d(&table[j])))
        .unwrap_or(0) as u16
}

/// The noisy behaviour: towards `target` with probability 0.6, a uniformly random action
/// otherwise.
fn behaviour(pos: [f32; 3], target: [f32; 3], rng: &mut impl Rng) -> [f32; 3] {
    if rng.random::<f32>() < 0.6 {
        std::array::from_fn(|d| ((target[d] - pos[d]) / SCALE).clamp(-1.0, 1.0))
    } else {
        std::array::from_fn(|_| rng.random_range(-1.0f32..=1.0))
    }
}

fn region_at(regions: &[Region], pos: &[f32; 3]) -> Option<usize> {
    regions
        .iter()
        .position(|r| distance(&r.centre, pos) < r.radius)
}

/// A dataset of `episodes` episodes: reach (`with_regions` false) or four regions.
pub(crate) fn dataset(episodes: usize, with_regions: bool, seed: u64) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let table = action_table();
    let regions = if with_regions { regions() } else { vec![] };
    let mut out = Vec::new();
    for _ in 0..episodes {
        let (mut pos, goal) = if with_regions {
            let start = loop {
                let p = random_point(&mut rng);
                if region_at(&regions, &p).is_none() {
                    break p;
                }
            };
            (
                start,
                fixed(&regions[rng.random_range(0..regions.len())].centre),
            )
        } else {
            ([0.0, 0.0, 0.15], random_point(&mut rng))
        };
        let mut vel = [0.0; 3];
        let mut steps = Vec::new();
        let (mut terminated, mut entered) = (false, None);
        for _ in 0..STEPS {
            let action = behaviour(pos, goal, &mut rng);
            let (next, next_vel) = step(pos, action);
            let success = distance(&next, &goal) < 0.05;
            steps.push(Step {
                observation: observation(pos, vel).to_vec(),
                state: Vec::new(),
                action: action.to_vec(),
                action_index: nearest_index(&table, action),
                reward: if success { 0.0 } else { -1.0 },
                achieved_goal: next.to_vec(),
            });
            pos = next;
            vel = next_vel;
            if with_regions {
                entered = region_at(&regions, &pos);
                terminated = entered.is_some();
            } else {
                terminated = success;
            }
            if terminated {
                break;
            }
        }
        out.push(Episode {
            desired_goal: goal.to_vec(),
            truncated: !terminated,
            final_observation: observation(pos, vel).to_vec(),
            final_state: Vec::new(),
            steps,
            terminated,
            region_entered: entered.map(|i| i as u8),
        });
    }
    Dataset {
        meta: DatasetMeta {
            scenario: if with_regions { "regions4" } else { "reach" }.into(),
            behaviour: "noisy".into(),
            seed,
            dimensions: Dimensions {
                state: Vec::new(),
                ..Dimensions::panda()
            },
            goal_in_observation: Some(vec![0, 1, 2]),
            action_table: table.iter().map(|row| row.to_vec()).collect(),
            regions,
            goal_range: (RANGE.0.to_vec(), RANGE.1.to_vec()),
            success_distance: 0.05,
            max_episode_steps: STEPS as u32,
            goal_step: SCALE,
        },
        episodes: out,
    }
}

/// Success rate of `act(obs, goal)` on `episodes` reach episodes.
pub(crate) fn reach_success(
    episodes: usize,
    seed: u64,
    mut act: impl FnMut(&[f32; OBS_DIM], &[f32; GOAL_DIM]) -> [f32; 3],
) -> f32 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut wins = 0;
    for _ in 0..episodes {
        let goal = random_point(&mut rng);
        let (mut pos, mut vel) = ([0.0, 0.0, 0.15], [0.0; 3]);
        for _ in 0..STEPS {
            (pos, vel) = step(pos, act(&observation(pos, vel), &goal));
            if distance(&pos, &goal) < 0.05 {
                wins += 1;
                break;
            }
        }
    }
    wins as f32 / episodes as f32
}

/// Success rate of `act(obs)` on `episodes` regions episodes for a task satisfied by the
/// regions `accepted` (by index).
pub(crate) fn regions_success(
    episodes: usize,
    seed: u64,
    accepted: &[usize],
    mut act: impl FnMut(&[f32; OBS_DIM]) -> [f32; 3],
) -> f32 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let regions = regions();
    let mut wins = 0;
    for _ in 0..episodes {
        let mut pos = loop {
            let p = random_point(&mut rng);
            if region_at(&regions, &p).is_none() {
                break p;
            }
        };
        let mut vel = [0.0; 3];
        for _ in 0..STEPS {
            (pos, vel) = step(pos, act(&observation(pos, vel)));
            if let Some(r) = region_at(&regions, &pos) {
                wins += accepted.contains(&r) as usize;
                break;
            }
        }
    }
    wins as f32 / episodes as f32
}
