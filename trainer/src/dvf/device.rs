//! What one DVF control step costs on a microcontroller, and the configuration that fits a
//! Cortex-M4 (at most 6.7 M instructions per control step; `docs/dvf.md`).
//!
//! A control step evaluates, for every behaviour goal the controller asks about (1 for reach,
//! up to `behaviour_goals` of a regions task's regions) and every entry of the action table,
//! one condition projection and `N x K` denoiser passes, plus `K` timestep projections. The
//! instruction estimate is fitted to the firmware's counts in qemu
//! (runtime/firmware/measure-controllers.sh: hidden 16, 24 and 32 at N = K = 2, and hidden 24
//! at N = 1, 2, 4 and K = 1, 2, 4; a test keeps the estimate within a tenth of each):
//! [`INSTRUCTIONS_PER_MAC`] per multiply-accumulate, [`INSTRUCTIONS_PER_ACTIVATION`] per hidden
//! unit of each pass's three Mish layers (the Mish with its `exp`, the two LayerNorms and the
//! residual add around it),
//! and [`INSTRUCTIONS_PER_PASS`] for each pass's sampler step, reward and op dispatch.
use serde::{Deserialize, Serialize};

use microvalue_model::dvf::networks::{DenoiserShape, DenoiserWidths};

/// Instructions per f32 multiply-accumulate on the Cortex-M4 (fitted).
pub const INSTRUCTIONS_PER_MAC: usize = 4;
/// Instructions per Mish activation and the normalisation around it (fitted).
pub const INSTRUCTIONS_PER_ACTIVATION: usize = 128;
/// Instructions per denoiser pass besides its layers: the DDIM step, the reward of the sample
/// and the network's op dispatch (fitted).
pub const INSTRUCTIONS_PER_PASS: usize = 6_500;
/// The budget for one DVF control step on the Cortex-M4.
pub const INSTRUCTION_BUDGET: usize = 6_700_000;
/// Entries of the Panda's action table.
pub const ACTIONS: usize = 27;
/// The Panda's denoiser widths (goal 3; condition 6 x 5 + 3 + 3 + 1), at which the estimate
/// was fitted.
pub const PANDA_WIDTHS: DenoiserWidths = DenoiserWidths {
    goal: 3,
    condition: 37,
};

/// A denoiser shape with its acting parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct DeviceConfig {
    /// Denoiser sizes.
    pub shape: DenoiserShape,
    /// Samples per action N.
    pub samples: usize,
    /// Sampler steps K.
    pub sampling_steps: usize,
    /// Behaviour goals a regions task is valued under (its regions nearest the tool).
    pub behaviour_goals: usize,
}

impl DeviceConfig {
    /// Multiply-accumulates of one control step that asks about `goals` goals.
    pub fn macs(&self, goals: usize) -> usize {
        goals
            * self
                .shape
                .macs_per_control_step(PANDA_WIDTHS, (ACTIONS, self.samples, self.sampling_steps))
    }

    /// Mish evaluations of one control step that asks about `goals` goals.
    pub fn activations(&self, goals: usize) -> usize {
        goals
            * self
                .shape
                .activations_per_control_step(ACTIONS, self.samples, self.sampling_steps)
    }

    /// Denoiser passes of one control step that asks about `goals` goals.
    pub fn passes(&self, goals: usize) -> usize {
        goals * ACTIONS * self.samples * self.sampling_steps
    }

    /// Estimated Cortex-M4 instructions of one control step that asks about `goals` goals.
    pub fn instructions(&self, goals: usize) -> usize {
        INSTRUCTIONS_PER_MAC * self.macs(goals)
            + INSTRUCTIONS_PER_ACTIVATION * self.activations(goals)
            + INSTRUCTIONS_PER_PASS * self.passes(goals)
    }
}

/// The device configuration (`microvalue train dvf --device`, `microvalue dvf eval --device`),
/// chosen from the measured trade-off of width, N, K and behaviour goals against success on
/// regions4 (`docs/dvf.md`, `docs/measurements/firmware-controllers.md`): hidden 24 at
/// N = K = 2 with the nearest region as the behaviour goal fits the budget with room to spare;
/// larger N buys little on the worst task, K = 1 or hidden 16 lose on it, and valuing a
/// three-region task under all its regions does not fit and acts worse.
pub const DEVICE: DeviceConfig = DeviceConfig {
    shape: DenoiserShape {
        hidden: 24,
        blocks: 1,
        time_embedding: 16,
    },
    samples: 2,
    sampling_steps: 2,
    behaviour_goals: 1,
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_device_configuration_fits_the_budget_for_every_task() {
        assert!(DEVICE.instructions(DEVICE.behaviour_goals) <= INSTRUCTION_BUDGET);
        // Every region of a three-region task as a behaviour goal does not fit (nor does it
        // in the firmware's counts); nor does the default h = 48, N = 8, K = 4, even for one goal.
        assert!(DEVICE.instructions(3) > INSTRUCTION_BUDGET);
        let default = DeviceConfig {
            shape: DenoiserShape::default(),
            samples: 8,
            sampling_steps: 4,
            behaviour_goals: 1,
        };
        assert!(default.instructions(1) > 4 * INSTRUCTION_BUDGET);
    }

    #[test]
    fn the_estimate_is_within_a_tenth_of_the_firmwares_counts() {
        // measure-controllers.sh, f32 blobs, mean instructions per step on regions4 `!A`.
        let measured = [
            (16, 2, 2, 1_606_115),
            (24, 2, 2, 2_247_780),
            (32, 2, 2, 2_966_303),
            (24, 1, 2, 1_213_740),
            (24, 4, 2, 4_316_621),
            (24, 2, 4, 4_295_785),
            (24, 2, 1, 1_225_940),
        ];
        for (hidden, samples, sampling_steps, count) in measured {
            let config = DeviceConfig {
                shape: DenoiserShape {
                    hidden,
                    ..DEVICE.shape
                },
                samples,
                sampling_steps,
                behaviour_goals: 1,
            };
            let estimate = config.instructions(1) as f64;
            let error = (estimate - count as f64).abs() / count as f64;
            assert!(
                error < 0.1,
                "h {hidden} N {samples} K {sampling_steps}: {estimate} vs {count}"
            );
        }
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
            behaviour_goals: 1,
        };
        let pass = 3 * 16 + 2 * 16 * 16 + 16 * 3;
        let condition = 37 * 16;
        assert_eq!(c.macs(1), 27 * 8 * pass + 27 * condition + 2 * 16 * 16);
        assert_eq!(c.macs(2), 2 * c.macs(1));
        assert_eq!(c.activations(1), 27 * 8 * 3 * 16);
    }
}
