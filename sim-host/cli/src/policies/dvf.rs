//! The DVF as a [`Policy`]: for each entry of the action table, `Q(s, a)` from N sampled
//! futures of the occupancy model, then the arg-max. One occupancy model serves every task;
//! only the reward changes.
//!
//! The condition carries the goal of the behaviour whose occupancy is sampled. Reach: the
//! observation's desired goal, which the data's behaviour was heading for. A regions task has
//! no single behaviour goal, so the controller values every action under the behaviour heading
//! for each of the task's regions nearest the tool (`ActingConfig::behaviour_goals` of them,
//! default 1) and keeps the best (generalised policy improvement over those behaviours):
//! `Q(s, a) = max_g Q(s, a; g)`. A goal-free model (trained with `--goal-dropout 1`) is asked
//! once, with the goal hidden.
use microvalue_model::dvf::condition::CONTEXT_STATES;
use microvalue_model::dvf::model::{choose_action, ActingConfig, DvfModel};
use microvalue_model::dvf::reward::{behaviour_goals, Reward};
use microvalue_model::widths::OBS_DIM;

use microvalue_runtime::control::DvfReward;
use microvalue_sim::env::{panda_action, Action, Observation};
use microvalue_sim::policy::{Policy, TaskSpec};

/// A trained DVF choosing actions from a discrete table.
#[derive(Clone)]
pub struct DvfCheckpointPolicy {
    model: DvfModel,
    acting: ActingConfig,
    actions: Vec<Vec<f32>>,
    reward: DvfReward,
    history: Vec<[f32; OBS_DIM]>,
    step: u64,
}

impl DvfCheckpointPolicy {
    /// A controller over `actions` (not empty) that values futures with `reward`.
    pub fn new(
        model: DvfModel,
        acting: ActingConfig,
        actions: Vec<Vec<f32>>,
        reward: DvfReward,
    ) -> anyhow::Result<Self> {
        anyhow::ensure!(
            !actions.is_empty(),
            "the DVF controller needs a non-empty action table"
        );
        for action in &actions {
            panda_action(action).map_err(anyhow::Error::msg)?;
        }
        Ok(DvfCheckpointPolicy {
            model,
            acting,
            actions,
            reward,
            history: Vec::with_capacity(CONTEXT_STATES + 1),
            step: 0,
        })
    }

    fn reward_for(&self, obs: &Observation, task: &TaskSpec) -> Reward {
        let goal = obs.desired_goal.to_vec();
        let radius = self.model.normaliser.success_distance;
        match (task, self.reward) {
            (TaskSpec::Reach, DvfReward::Dense) => Reward::GoalDistance { goal },
            (TaskSpec::Reach, DvfReward::Sparse) => Reward::GoalReached { goal, radius },
            (TaskSpec::Regions { regions, task }, DvfReward::Dense) => {
                Reward::nearest_region_of_task(task, regions)
            }
            (TaskSpec::Regions { regions, task }, DvfReward::Sparse) => {
                Reward::for_task(task, regions)
            }
            (_, DvfReward::Learned) => Reward::Learned { goal },
        }
    }
}

impl Policy for DvfCheckpointPolicy {
    fn reset(&mut self, seed: u64) {
        self.history.clear();
        self.step = 0;
        self.acting.seed = seed;
    }

    fn act(&mut self, obs: &Observation, task: &TaskSpec) -> Action {
        if self.history.len() > CONTEXT_STATES {
            self.history.remove(0);
        }
        self.history.push(obs.observation);
        let reward = self.reward_for(obs, task);
        let goals: Vec<Option<Vec<f32>>> = match task {
            _ if !self.model.uses_goal => vec![None],
            TaskSpec::Reach => vec![Some(obs.desired_goal.to_vec())],
            TaskSpec::Regions { regions, task } => behaviour_goals(
                task,
                regions,
                &obs.achieved_goal,
                self.acting.behaviour_goals,
            )
            .into_iter()
            .map(Some)
            .collect(),
        };
        let mut best: Option<(usize, f32)> = None;
        for goal in goals {
            let scores = choose_action(
                &self.model,
                &self.acting,
                &self.history,
                goal.as_deref(),
                &self.actions,
                &reward,
                self.step,
            )
            .map(|(_, scores)| scores)
            .unwrap_or_default();
            for (i, q) in scores.into_iter().enumerate() {
                if best.is_none_or(|(_, b)| q > b) {
                    best = Some((i, q));
                }
            }
        }
        self.step += 1;
        // The history was just pushed and the table is non-empty (checked in `new`), so
        // `choose_action` cannot fail and a task has at least one region; staying put is the
        // safe answer if either ever did not hold.
        // Every entry is a Panda action (checked in `new`).
        best.and_then(|(i, _)| panda_action(&self.actions[i]).ok())
            .unwrap_or([0.0; 3])
    }
}
