//! The DVF as a [`Controller`]: for each entry of the action table, `Q(s, a)` from N sampled
//! futures of the occupancy model, then the arg-max. One occupancy model serves every task;
//! only the reward changes.
use microvalue_trainer::dataset::{ACTION_DIM, OBS_DIM};
use microvalue_trainer::dvf::data::CONTEXT_STATES;
use microvalue_trainer::dvf::model::{choose_action, ActingConfig, DvfModel};
use microvalue_trainer::dvf::reward::Reward;

use crate::controller::{Controller, TaskSpec};
use crate::env::{Action, Observation};

/// Which reward the controller values futures with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum DvfReward {
    /// Reach: `-||x - g||`; regions: minus the distance to the nearest region of the task.
    Dense,
    /// Reach: 0 within 5 cm of the goal, else -1; regions: the indicator of the task's regions.
    Sparse,
    /// The learned reward model `r_psi(x, g)` (reach).
    Learned,
}

/// A trained DVF choosing actions from a discrete table.
pub struct DvfController {
    model: DvfModel,
    acting: ActingConfig,
    actions: Vec<[f32; ACTION_DIM]>,
    reward: DvfReward,
    history: Vec<[f32; OBS_DIM]>,
    step: u64,
}

impl DvfController {
    /// A controller over `actions` (not empty) that values futures with `reward`.
    pub fn new(
        model: DvfModel,
        acting: ActingConfig,
        actions: Vec<[f32; ACTION_DIM]>,
        reward: DvfReward,
    ) -> anyhow::Result<Self> {
        anyhow::ensure!(
            !actions.is_empty(),
            "the DVF controller needs a non-empty action table"
        );
        Ok(DvfController {
            model,
            acting,
            actions,
            reward,
            history: Vec::with_capacity(CONTEXT_STATES + 1),
            step: 0,
        })
    }

    fn reward_for(&self, obs: &Observation, task: &TaskSpec) -> Reward {
        let goal = obs.desired_goal;
        match (task, self.reward) {
            (TaskSpec::Reach, DvfReward::Dense) => Reward::GoalDistance { goal },
            (TaskSpec::Reach, DvfReward::Sparse) => Reward::GoalReached { goal, radius: 0.05 },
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

impl Controller for DvfController {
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
        let chosen = choose_action(
            &self.model,
            &self.acting,
            &self.history,
            &self.actions,
            &reward,
            self.step,
        )
        .map(|(best, _)| self.actions[best]);
        self.step += 1;
        // The history was just pushed and the table is non-empty (checked in `new`), so
        // `choose_action` cannot fail; staying put is the safe answer if it ever did.
        chosen.unwrap_or([0.0; ACTION_DIM])
    }
}
