//! Dataset format v1: episodes of robot interaction collected by a behaviour policy.
//!
//! The sim-host writes these files; the trainer only reads them, so the trainer
//! never depends on the simulator. The byte layout is specified in `FORMAT.md`
//! beside this file.
use serde::{Deserialize, Serialize};

/// Current dataset format version.
pub const FORMAT_VERSION: u32 = 1;

/// Dimension of an observation: TCP position (3) and TCP linear velocity (3).
pub const OBS_DIM: usize = 6;
/// Dimension of an achieved / desired goal: a TCP position in the world frame.
pub const GOAL_DIM: usize = 3;
/// Dimension of a continuous action.
pub const ACTION_DIM: usize = 3;
/// Number of revolute joints of the Panda.
pub const JOINTS: usize = 7;

/// A whole dataset: metadata and episodes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dataset {
    /// How the data was produced.
    pub meta: DatasetMeta,
    /// The episodes, in collection order.
    pub episodes: Vec<Episode>,
}

/// How a dataset was produced.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DatasetMeta {
    /// Scenario name, e.g. `reach` or `regions4`.
    pub scenario: String,
    /// Behaviour policy name, e.g. `noisy`, `random`, `mixed`.
    pub behaviour: String,
    /// Seed the collection was started from.
    pub seed: u64,
    /// Target regions of a multi-goal scenario (empty for single-goal reach).
    pub regions: Vec<Region>,
    /// Goal range, world frame: (min, max) corners.
    pub goal_range: ([f32; GOAL_DIM], [f32; GOAL_DIM]),
    /// Success distance in metres (0.05).
    pub success_distance: f32,
    /// Most actions in an episode before truncation (50).
    pub max_episode_steps: u32,
    /// TCP displacement per unit action in metres (0.05).
    pub action_scale: f32,
    /// The discrete action table the `action_index` fields refer to.
    pub action_table: Vec<[f32; ACTION_DIM]>,
}

/// A spherical target region of a multi-goal scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Region {
    /// Single-letter name used in task expressions (`A`, `B`, ...).
    pub name: char,
    /// Centre in the world frame.
    pub centre: [f32; GOAL_DIM],
    /// Radius in metres.
    pub radius: f32,
}

/// One episode: `steps.len()` actions and the observation after the last one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    /// The goal the behaviour was given (reach) or the centre of the region it aimed at.
    pub desired_goal: [f32; GOAL_DIM],
    /// One record per action.
    pub steps: Vec<Step>,
    /// Observation after the last action.
    pub final_observation: [f32; OBS_DIM],
    /// Joint angles after the last action.
    pub final_joint_positions: [f32; JOINTS],
    /// True when the episode ended in an absorbing state (success / region entered).
    pub terminated: bool,
    /// True when the episode was cut by the time limit.
    pub truncated: bool,
    /// Index into `DatasetMeta::regions` of the region the episode ended in, if any.
    pub region_entered: Option<u8>,
}

/// One transition's data at time t.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Step {
    /// Observation s_t.
    pub observation: [f32; OBS_DIM],
    /// Joint angles at t (enough, with velocities, to restore the simulator).
    pub joint_positions: [f32; JOINTS],
    /// Joint velocities at t.
    pub joint_velocities: [f32; JOINTS],
    /// The continuous action a_t that was executed, in [-1, 1]^3.
    pub action: [f32; ACTION_DIM],
    /// Index of the nearest entry of the action table.
    pub action_index: u8,
    /// Sparse reward r_t for the episode's desired goal (-1 or 0).
    pub reward: f32,
    /// Achieved goal after the action: phi(s_{t+1}).
    pub achieved_goal: [f32; GOAL_DIM],
}
