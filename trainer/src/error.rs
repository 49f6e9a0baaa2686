//! The trainer's error type.
use std::path::PathBuf;

/// Everything that can go wrong while training, checkpointing or loading a trained model.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrainerError {
    /// A dataset, checkpoint or model could not be read or used (`microvalue-model` says why).
    #[error(transparent)]
    Model(#[from] microvalue_model::ModelError),
    /// `--resume` was asked for a run whose configuration or data differ from the saved one.
    #[error(
        "cannot resume {path}: {reason} (start a fresh run in another directory, or drop --resume)"
    )]
    ResumeMismatch {
        /// The checkpoint directory.
        path: PathBuf,
        /// What differs.
        reason: String,
    },
    /// The dataset cannot train this learner.
    #[error("dataset unusable: {0}")]
    BadDataset(String),
    /// The configuration is invalid.
    #[error("invalid configuration: {0}")]
    BadConfig(String),
    /// A training step's loss or the trained weights are NaN or infinite; the run stops
    /// before writing them, so the checkpoint on disk is the last good one.
    #[error(
        "training diverged at step {step}: {what} is {value}; the checkpoint on disk is the \
         last good one (try a lower learning rate)"
    )]
    Diverged {
        /// The 1-based step after which the value was seen.
        step: u64,
        /// What was not finite (`the loss`, `weight q.0.weight`, ...).
        what: String,
        /// The value.
        value: f32,
    },
    /// burn failed to save or load a record.
    #[error("tensor record: {0}")]
    Record(String),
}

/// Result with [`TrainerError`].
pub type Result<T> = std::result::Result<T, TrainerError>;
