//! Subcommands of `microvalue`, one module each, and the options they share.
use clap::Args;
use microvalue_sim::scenario::Scenario;

pub mod collect;
pub mod demo;
pub mod eval;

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
