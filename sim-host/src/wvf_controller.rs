//! A trained World Value Function checkpoint as a [`Controller`].
use std::path::Path;

use microvalue_trainer::wvf::WvfPolicy;

use crate::controller::{Controller, TaskSpec};
use crate::env::{Action, Observation};

/// Acts with a WVF checkpoint: `argmax_a max_{g in G} Q(s, g, a)` for the episode's goal
/// (reach) or for the composition of the base WVFs that the task expression names (regions).
pub struct WvfController {
    policy: WvfPolicy,
}

impl WvfController {
    /// Loads the checkpoint in `dir`.
    pub fn load(dir: &Path) -> microvalue_trainer::Result<Self> {
        Ok(WvfController {
            policy: WvfPolicy::load(dir, 0)?,
        })
    }

    /// Checks that the model can act on `task` (a regions model for a task expression whose
    /// regions it has WVFs for; any model for reach), so that [`act`](Controller::act) cannot
    /// fail during an evaluation.
    pub fn check(
        &mut self,
        task: &TaskSpec,
        probe: &Observation,
    ) -> microvalue_trainer::Result<()> {
        self.choose(probe, task).map(|_| ())
    }

    fn choose(&mut self, obs: &Observation, task: &TaskSpec) -> microvalue_trainer::Result<Action> {
        match task {
            TaskSpec::Reach => self.policy.act_goal(&obs.observation, &obs.desired_goal),
            TaskSpec::Regions { task, .. } => self.policy.act_task(&obs.observation, task),
        }
    }
}

impl Controller for WvfController {
    fn reset(&mut self, seed: u64) {
        self.policy.reseed(seed);
    }

    fn act(&mut self, obs: &Observation, task: &TaskSpec) -> Action {
        // `check` has ruled out the only failures (a task the model has no WVFs for).
        self.choose(obs, task).unwrap_or([0.0; 3])
    }
}
