//! Subcommands of `microvalue`, one module each, and the options they share.
use clap::Args;
use microvalue_sim::scenario::Scenario;

pub mod act;
pub mod collect;
pub mod demo;
pub mod eval;
pub mod export;
pub mod inspect;

/// The scenario options shared by subcommands that run the simulation.
#[derive(Args, Debug, Clone)]
pub struct ScenarioArgs {
    /// Scenario: `reach` (Panda-Gym reach) or `regions4` (4 target regions A-D).
    #[arg(long, default_value = "reach")]
    pub scenario: String,
    /// Seed of the region layout of a multi-goal scenario.
    #[arg(long, default_value_t = 0)]
    pub layout_seed: u64,
}

impl ScenarioArgs {
    /// The scenario these options name.
    pub fn scenario(&self) -> anyhow::Result<Scenario> {
        Ok(Scenario::by_name(&self.scenario, self.layout_seed)?)
    }
}

/// How a DVF blob values sampled futures (`eval --model`, `act`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum RewardArg {
    /// Reach: `-||x - g||`; regions: minus the distance to the nearest region of the task.
    Dense,
    /// Reach: 0 within 5 cm of the goal, else -1; regions: the task's region indicator.
    Sparse,
    /// The blob's learned reward network (reach).
    Learned,
}

impl From<RewardArg> for microvalue_runtime::control::DvfReward {
    fn from(arg: RewardArg) -> Self {
        match arg {
            RewardArg::Dense => Self::Dense,
            RewardArg::Sparse => Self::Sparse,
            RewardArg::Learned => Self::Learned,
        }
    }
}
