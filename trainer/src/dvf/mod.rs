//! The Diffusion Value Function (`docs/method.md#diffusion-value-function`): a conditional
//! diffusion model of the behaviour's discounted occupancy over future tool (TCP) positions, a
//! reward model, and the value read-out `Q(s, a) = mean r(x) / (1 - gamma)` that one model
//! serves for every task.
//!
//! * [`schedule`]: the cosine schedule (`T = 100`, betas clipped at 0.999) and the K-step
//!   DDIM timetable on trailing timesteps with explicit `(abar_t, abar_prev)` pairs;
//! * [`data`]: normalisation, conditions `c = (s, a, last L = 4 states, behaviour goal)` and
//!   the Monte Carlo geometric-offset targets, with the handling of episode ends;
//! * [`denoiser`]: the denoiser and reward model in burn, and their f32 twins;
//! * [`sampler`]: the deterministic K-step DDIM sampler and 100-step ancestral sampling;
//! * [`device`]: what a control step costs on a Cortex-M4, and the device configuration;
//! * [`distill`]: distillation of the denoiser into one made for the K-step sampler;
//! * [`reward`]: analytic rewards (goal distance, region indicators) and the learned one;
//! * [`model`]: a trained model: sampling futures, Q, and the arg-max action choice;
//! * [`metrics`]: energy distance, Spearman correlation, relative RMSE;
//! * [`learner`] and [`run`]: training steps, checkpoints and `--resume`.
use std::path::Path;

pub mod data;
pub mod denoiser;
pub mod dense;
pub mod device;
pub mod distill;
pub mod evaluate;
pub mod learner;
pub mod metrics;
pub mod model;
pub mod reward;
pub mod run;
pub mod sampler;
pub mod schedule;
#[cfg(test)]
pub(crate) mod testdata;

/// Everything that can go wrong in DVF training and use.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DvfError {
    /// A file, checkpoint or resume problem shared with every trainer.
    #[error(transparent)]
    Trainer(#[from] crate::TrainerError),
    /// The dataset cannot train a DVF.
    #[error("dataset unusable for DVF: {0}")]
    BadDataset(String),
    /// An invalid configuration.
    #[error("invalid DVF configuration: {0}")]
    BadConfig(String),
    /// A sampler with an unsupported number of steps.
    #[error("the fixed sampler takes 1 to {max} steps, not {steps}")]
    BadSamplingSteps {
        /// Steps asked for.
        steps: usize,
        /// Most steps supported.
        max: usize,
    },
    /// Bad input to a trained model.
    #[error("bad input: {0}")]
    BadInput(String),
    /// burn could not save or load a record.
    #[error("tensor record: {0}")]
    Record(String),
}

impl DvfError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        DvfError::Trainer(crate::TrainerError::io(path, source))
    }
}
