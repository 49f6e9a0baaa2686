//! Version 1 of the dataset format: the Panda reach task's fixed widths (observation 6,
//! goal 3, action 3, 7 joints). Files of this version are decoded with these types and
//! read as version 2 (`FORMAT.md`, "Version 1").
use serde::Deserialize;

use super::{Dataset, DatasetMeta, Dimensions, Episode, Region, Step};
use crate::Result;

/// The version number in a version-1 header.
pub const VERSION: u32 = 1;

#[derive(Deserialize)]
struct DatasetV1 {
    meta: MetaV1,
    episodes: Vec<EpisodeV1>,
}

#[derive(Deserialize)]
struct MetaV1 {
    scenario: String,
    behaviour: String,
    seed: u64,
    regions: Vec<RegionV1>,
    goal_range: ([f32; 3], [f32; 3]),
    success_distance: f32,
    max_episode_steps: u32,
    action_scale: f32,
    action_table: Vec<[f32; 3]>,
}

#[derive(Deserialize)]
struct RegionV1 {
    name: char,
    centre: [f32; 3],
    radius: f32,
}

#[derive(Deserialize)]
struct EpisodeV1 {
    desired_goal: [f32; 3],
    steps: Vec<StepV1>,
    final_observation: [f32; 6],
    // Version 2's final state is positions and velocities; version 1 logged positions only,
    // so its final state is read as absent.
    _final_joint_positions: [f32; 7],
    terminated: bool,
    truncated: bool,
    region_entered: Option<u8>,
}

#[derive(Deserialize)]
struct StepV1 {
    observation: [f32; 6],
    joint_positions: [f32; 7],
    joint_velocities: [f32; 7],
    action: [f32; 3],
    action_index: u8,
    reward: f32,
    achieved_goal: [f32; 3],
}

/// Decodes a version-1 payload as a version-2 dataset with the Panda's dimensions.
pub fn decode(payload: &[u8]) -> Result<Dataset> {
    let old: DatasetV1 = postcard::from_bytes(payload)?;
    let meta = old.meta;
    Ok(Dataset {
        meta: DatasetMeta {
            scenario: meta.scenario,
            behaviour: meta.behaviour,
            seed: meta.seed,
            dimensions: Dimensions::panda(),
            goal_in_observation: Some(vec![0, 1, 2]),
            action_table: meta.action_table.iter().map(|row| row.to_vec()).collect(),
            regions: meta
                .regions
                .into_iter()
                .map(|r| Region {
                    name: r.name,
                    centre: r.centre.to_vec(),
                    radius: r.radius,
                })
                .collect(),
            goal_range: (meta.goal_range.0.to_vec(), meta.goal_range.1.to_vec()),
            success_distance: meta.success_distance,
            max_episode_steps: meta.max_episode_steps,
            goal_step: meta.action_scale,
        },
        episodes: old
            .episodes
            .into_iter()
            .map(|e| Episode {
                desired_goal: e.desired_goal.to_vec(),
                steps: e
                    .steps
                    .into_iter()
                    .map(|s| Step {
                        observation: s.observation.to_vec(),
                        state: [s.joint_positions, s.joint_velocities].concat(),
                        action: s.action.to_vec(),
                        action_index: u16::from(s.action_index),
                        reward: s.reward,
                        achieved_goal: s.achieved_goal.to_vec(),
                    })
                    .collect(),
                final_observation: e.final_observation.to_vec(),
                final_state: Vec::new(),
                terminated: e.terminated,
                truncated: e.truncated,
                region_entered: e.region_entered,
            })
            .collect(),
    })
}
