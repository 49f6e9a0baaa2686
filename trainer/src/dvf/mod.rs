//! Training the Diffusion Value Function (`docs/method.md#diffusion-value-function`): a conditional
//! diffusion model of the behaviour's discounted occupancy over future tool (TCP) positions, a
//! reward model, and the value read-out `Q(s, a) = mean r(x) / (1 - gamma)` that one model
//! serves for every task. The trained model (condition, f32 networks, samplers, rewards,
//! acting) is `microvalue_model::dvf`.
//!
//! * [`data`]: conditions for every transition and the Monte Carlo geometric-offset targets,
//!   with the handling of episode ends;
//! * [`denoiser`]: the denoiser and reward model in burn, and their f32 twins;
//! * [`device`]: what a control step costs on a Cortex-M4, and the device configuration;
//! * [`distill`]: distillation of the denoiser into one made for the K-step sampler;
//! * [`learner`]: the training steps, as a [`Learner`] of the shared training loop, which
//!   [`train`] runs (progress, checkpoints, `--resume`).
use crate::training::{self, Learner, RunReport, RunSpec};
use crate::Result;
use microvalue_model::checkpoint::DatasetInfo;
use microvalue_model::dataset::Dataset;

pub mod data;
pub mod denoiser;
pub mod device;
pub mod distill;
pub mod learner;
#[cfg(test)]
pub(crate) mod testdata;

/// Trains `learner` (built on `dataset`) to `learner.config().total_steps()` as `run` says
/// (progress bar, checkpoints, `--resume`); `run.kind`, `run.config`, `run.dataset` and
/// `run.steps` are filled in here.
///
/// A resumed run must have the same configuration, with one exception: a run without
/// distillation may be resumed with another step count, which extends (or ends) its training.
/// With distillation the step count stays part of the configuration, since distillation
/// follows the training steps.
pub fn train(
    learner: &mut learner::DvfLearner,
    dataset: &Dataset,
    mut run: RunSpec,
) -> Result<RunReport> {
    let config = learner.config();
    let mut key = serde_json::to_value(config).expect("a configuration always encodes");
    if config.distill_steps == 0 {
        if let Some(fields) = key.as_object_mut() {
            fields.remove("steps");
        }
    }
    run.kind = "dvf".into();
    run.config = key;
    run.dataset = DatasetInfo::of(dataset);
    run.steps = config.total_steps();
    training::run(learner as &mut dyn Learner, &run)
}

#[cfg(test)]
mod tests;
