//! What one DVF control step costs on a microcontroller, and the configuration that fits a
//! Cortex-M4 (issue 6: at most 6.7 M instructions per control step).
//!
//! A control step evaluates, for every goal the controller asks about (1 for reach, the task's
//! regions for a regions task) and every entry of the action table, one condition projection
//! and `N x K` denoiser passes, plus `K` timestep projections. The instruction estimate uses
//! the runtime's measured cost of about [`INSTRUCTIONS_PER_MAC`] instructions per f32
//! multiply-accumulate (runtime/firmware/measure.sh) and [`INSTRUCTIONS_PER_MISH`] per Mish (one
//! `exp`); LayerNorm is left out (two per pass, a few percent of the total).
use serde::{Deserialize, Serialize};

use crate::dvf::denoiser::DenoiserShape;

/// Instructions per multiply-accumulate on the Cortex-M4 (measured 5.3 to 6.6 for dense layers).
pub const INSTRUCTIONS_PER_MAC: usize = 6;
/// Instructions per Mish with one `exp` (estimated 40 to 80).
pub const INSTRUCTIONS_PER_MISH: usize = 60;
/// Issue 6's budget for one DVF control step.
pub const INSTRUCTION_BUDGET: usize = 6_700_000;
/// Entries of the default action table.
pub const ACTIONS: usize = 27;

/// A denoiser shape with its acting parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct DeviceConfig {
    /// Denoiser sizes.
    pub shape: DenoiserShape,
    /// Samples per action N.
    pub samples: usize,
    /// Sampler steps K.
    pub sampling_steps: usize,
}

impl DeviceConfig {
    /// Multiply-accumulates of one control step that asks about `goals` goals.
    pub fn macs(&self, goals: usize) -> usize {
        goals
            * self
                .shape
                .macs_per_control_step(ACTIONS, self.samples, self.sampling_steps)
    }

    /// Mish evaluations of one control step that asks about `goals` goals.
    pub fn activations(&self, goals: usize) -> usize {
        goals
            * self
                .shape
                .activations_per_control_step(ACTIONS, self.samples, self.sampling_steps)
    }

    /// Estimated Cortex-M4 instructions of one control step that asks about `goals` goals.
    pub fn instructions(&self, goals: usize) -> usize {
        INSTRUCTIONS_PER_MAC * self.macs(goals) + INSTRUCTIONS_PER_MISH * self.activations(goals)
    }
}

/// The device configuration (`microvalue train dvf --device`, `microvalue dvf eval --device`),
/// chosen from the measured trade-off in sim-host/docs/dvf.md: success on regions4 was flat
/// (93.6 to 94.5% mean over the tasks) across every configuration measured; with 500 episodes
/// per task, width 16 at N = K = 2 left `!A` at 85.0%, width 24 kept every task at 89.6% or
/// more. Its worst regions4 task (three regions, `!A`) is estimated at 4.4 M instructions,
/// two thirds of [`INSTRUCTION_BUDGET`], leaving room for small layers costing more per MAC
/// than the dense benchmark.
pub const DEVICE: DeviceConfig = DeviceConfig {
    shape: DenoiserShape {
        hidden: 24,
        blocks: 1,
        time_embedding: 16,
    },
    samples: 2,
    sampling_steps: 2,
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_device_configuration_fits_the_budget_for_three_goals() {
        assert!(DEVICE.instructions(3) <= INSTRUCTION_BUDGET);
        // The default h = 48, N = 8, K = 4 is far over, even for one goal.
        let default = DeviceConfig {
            shape: DenoiserShape::default(),
            samples: 8,
            sampling_steps: 4,
        };
        assert!(default.instructions(1) > 4 * INSTRUCTION_BUDGET);
    }

    #[test]
    fn costs_count_every_pass_and_projection() {
        let c = DeviceConfig {
            shape: DenoiserShape {
                hidden: 16,
                blocks: 1,
                time_embedding: 16,
            },
            samples: 4,
            sampling_steps: 2,
        };
        let pass = 3 * 16 + 2 * 16 * 16 + 16 * 3;
        let condition = crate::dvf::data::COND_DIM * 16;
        assert_eq!(c.macs(1), 27 * 8 * pass + 27 * condition + 2 * 16 * 16);
        assert_eq!(c.macs(2), 2 * c.macs(1));
        assert_eq!(c.activations(1), 27 * 8 * 3 * 16);
    }
}
