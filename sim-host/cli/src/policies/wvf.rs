//! A trained World Value Function checkpoint as a [`Policy`].
use std::path::Path;

use microvalue_model::wvf::WvfPolicy;
use microvalue_runtime::task::TaskExpr;

use microvalue_sim::env::{panda_action, Action, EnvConfig, Observation, ReachEnv};
use microvalue_sim::evaluate::{evaluate, EpisodeOutcome};
use microvalue_sim::policy::{Policy, TaskSpec};
use microvalue_sim::scenario::Scenario;

/// Acts with a WVF checkpoint: `argmax_a max_{g in G} Q(s, g, a)` for the episode's goal
/// (reach) or for the composition of the base WVFs that the task expression names (regions).
#[derive(Clone)]
pub struct WvfCheckpointPolicy {
    policy: WvfPolicy,
}

impl WvfCheckpointPolicy {
    /// Loads the checkpoint in `dir`.
    pub fn load(dir: &Path) -> microvalue_model::Result<Self> {
        Ok(WvfCheckpointPolicy {
            policy: WvfPolicy::load(dir, 0)?,
        })
    }

    /// Checks that the model can act on `task` (a regions model for a task expression whose
    /// regions it has WVFs for; any model for reach), so that [`act`](Policy::act) cannot
    /// fail during an evaluation.
    pub fn check(&mut self, task: &TaskSpec, probe: &Observation) -> microvalue_model::Result<()> {
        self.choose(probe, task).map(|_| ())
    }

    /// Checks the model against `task` on the first observation of evaluation `seed`, then
    /// runs `episodes` episodes with the evaluator of `microvalue eval`.
    pub fn evaluate(
        &mut self,
        config: &EnvConfig,
        scenario: &Scenario,
        task: &TaskSpec,
        episodes: u64,
        seed: u64,
    ) -> microvalue_model::Result<Vec<EpisodeOutcome>> {
        let mut probe_env = ReachEnv::new(config.clone(), scenario.clone());
        if let TaskSpec::Regions { task, .. } = task {
            probe_env.set_task(Some(TaskExpr::clone(task)));
        }
        self.check(task, &probe_env.reset(seed))?;
        Ok(evaluate(
            config,
            scenario,
            task,
            || self.clone(),
            episodes,
            seed,
        ))
    }

    fn choose(&mut self, obs: &Observation, task: &TaskSpec) -> microvalue_model::Result<Action> {
        let action = match task {
            TaskSpec::Reach => self.policy.act_goal(&obs.observation, &obs.desired_goal),
            TaskSpec::Regions { task, .. } => self.policy.act_task(&obs.observation, task),
        }?;
        panda_action(&action).map_err(microvalue_model::ModelError::BadConfig)
    }
}

impl Policy for WvfCheckpointPolicy {
    fn reset(&mut self, seed: u64) {
        self.policy.reseed(seed);
    }

    fn act(&mut self, obs: &Observation, task: &TaskSpec) -> Action {
        // `check` has ruled out the only failures (a task the model has no WVFs for).
        self.choose(obs, task).unwrap_or([0.0; 3])
    }
}
