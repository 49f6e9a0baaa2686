//! World Value Functions (`docs/method.md#world-value-functions`) learned offline from a
//! dataset.
//!
//! A WVF `Q_bar(s, g, a)` is the value of ending at goal `g`. One network holds every head the
//! scenario needs ([`Head`]): the single goal-conditioned WVF of reach, or one base WVF per region
//! plus SUP and INF for the regions scenario, so one pass per goal gives every head's values.
//!
//! * [`data`]: transitions, the goal buffer (terminal achieved states of the data), hindsight
//!   goal sampling and the extended reward;
//! * [`discrete`]: offline DQN and discrete BCQ over the action table;
//! * [`continuous`]: continuous BCQ (VAE generator, perturbation actor, twin critics).
//!
//! The trained model (heads, inputs, composition, acting) is `microvalue_model::wvf`.
use serde::{Deserialize, Serialize};

use crate::training::{self, Learner, RunReport, RunSpec};
use crate::{Result, TrainerError};
use microvalue_model::checkpoint::DatasetInfo;
use microvalue_model::dataset::Dataset;
use microvalue_model::wvf::{Algo, CbcqConfig, Head};

pub mod continuous;
pub mod data;
pub mod discrete;
#[cfg(test)]
mod synthetic;
#[cfg(test)]
mod tests;

pub use data::{GoalSampling, WvfData};

/// Configuration of a WVF training run (everything but the number of steps, which may grow on
/// resume).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WvfConfig {
    /// The learner.
    pub algo: Algo,
    /// Seed of weights, batches and goals.
    pub seed: u64,
    /// Hidden widths of every network.
    pub hidden: Vec<usize>,
    /// Transitions per step.
    pub batch: usize,
    /// Adam learning rate at step 0.
    pub lr: f64,
    /// Offline DQN and discrete BCQ: the learning rate of step `t` is
    /// `lr / (1 + t / lr_decay_steps)` (0: constant; also the value of a checkpoint without
    /// the field).
    ///
    /// The final weights of a constant rate still move by the rate's size at every step, and
    /// which side of the value landscape they stop on is the seed's luck; decaying to a third by
    /// 20k steps lets every seed settle (`docs/wvf.md`).
    #[serde(default)]
    pub lr_decay_steps: u64,
    /// Discount.
    pub gamma: f32,
    /// Target networks are copied from the online ones every this many steps.
    pub target_every: u64,
    /// Discrete BCQ threshold tau.
    pub bcq_tau: f32,
    /// How training goals are drawn.
    pub goal_sampling: GoalSampling,
    /// Goals per region in the acting goal set (regions scenario).
    ///
    /// The default is one: a regions goal is reached by entering its region, so in theory every
    /// goal of a region has the same values, and a control step costs one pass of the networks
    /// per goal (at most 1.0 M Cortex-M4 instructions per step; `docs/wvf.md`).
    pub goals_per_region: usize,
    /// Continuous-BCQ settings.
    pub cbcq: CbcqConfig,
    /// Offline DQN and discrete BCQ: the last this many steps of the run compute every network
    /// with its weights on the int8 grid, and the checkpoints written then hold those weights
    /// ([`crate::weight_grid`]); 0 (the default, also for a checkpoint without the field):
    /// float weights throughout. The phase counts back from the steps the run is
    /// asked for now: resumed with more steps, it ends at the new end, and the int8 steps already
    /// run stay as they were.
    #[serde(default, skip_serializing_if = "crate::weight_grid::no_int8_steps")]
    pub int8_steps: u64,
}

impl WvfConfig {
    /// The defaults for `algo`.
    pub fn new(algo: Algo) -> Self {
        WvfConfig {
            algo,
            seed: 0,
            hidden: vec![64, 64],
            batch: 256,
            lr: 1e-3,
            lr_decay_steps: 10_000,
            gamma: 0.98,
            target_every: 500,
            bcq_tau: 0.3,
            goal_sampling: GoalSampling { hindsight: 0.5 },
            goals_per_region: 1,
            cbcq: CbcqConfig::default(),
            int8_steps: 0,
        }
    }

    /// The learning rate of step `step` (see [`WvfConfig::lr_decay_steps`]).
    pub fn learning_rate(&self, step: u64) -> f64 {
        crate::training::decayed_learning_rate(self.lr, self.lr_decay_steps, step)
    }

    fn check(&self) -> Result<()> {
        let bad = |m: &str| Err(TrainerError::BadConfig(m.into()));
        if self.batch == 0 {
            return bad("batch must be at least 1");
        }
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return bad("hidden widths must be non-empty and positive");
        }
        if !(0.0..1.0).contains(&self.gamma) {
            return bad("gamma must lie in [0, 1)");
        }
        if !(0.0..=1.0).contains(&self.bcq_tau) {
            return bad("bcq tau must lie in [0, 1]");
        }
        if self.target_every == 0 {
            return bad("target_every must be at least 1");
        }
        if self.algo == Algo::Cbcq && self.cbcq.candidates == 0 {
            return bad("continuous BCQ needs at least one candidate action");
        }
        if self.algo == Algo::Cbcq && self.int8_steps > 0 {
            return bad(
                "continuous BCQ has no int8 blob form, so no int8 steps: train dqn or bcq on the int8 grid",
            );
        }
        Ok(())
    }
}

/// Trains a WVF on `dataset` as `run` says (progress bar, checkpoints, resume), returning the
/// run's report. `run.kind` and `run.config` are filled in from `config`.
pub fn train(dataset: &Dataset, config: &WvfConfig, mut run: RunSpec) -> Result<RunReport> {
    config.check()?;
    if config.int8_steps > run.steps {
        return Err(TrainerError::BadConfig(format!(
            "{} steps on the int8 grid is more than the run's {} steps",
            config.int8_steps, run.steps
        )));
    }
    let data = WvfData::new(dataset, config.gamma)?;
    let goal_set = if data.heads == [Head::Reach] {
        Vec::new()
    } else {
        data.goal_set(config.goals_per_region)
    };
    let info = microvalue_model::wvf::ModelInfo {
        algo: config.algo,
        heads: data.heads.clone(),
        normaliser: data.normaliser.clone(),
        action_table: dataset.meta.action_table.clone(),
        goal_set,
        rewards: data.rewards,
        bcq_tau: (config.algo == Algo::Bcq).then_some(config.bcq_tau),
        cbcq: (config.algo == Algo::Cbcq).then(|| config.cbcq.clone()),
        regions: dataset.meta.regions.clone(),
    };
    run.kind = "wvf".into();
    run.config = serde_json::to_value(config).expect("config encodes");
    run.dataset = DatasetInfo::of(dataset);
    let mut learner: Box<dyn Learner> = match config.algo {
        Algo::Dqn | Algo::Bcq => Box::new(discrete::DiscreteLearner::new(
            data,
            config.clone(),
            info,
            run.steps,
        )),
        Algo::Cbcq => Box::new(continuous::ContinuousLearner::new(
            data,
            config.clone(),
            info,
        )),
    };
    training::run(learner.as_mut(), &run)
}
