//! The trainer's error type.
use std::path::PathBuf;

/// Everything that can go wrong while training, checkpointing or loading a trained model.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrainerError {
    /// A file could not be read or written.
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A checkpoint is missing a piece or holds something this version cannot read.
    #[error("checkpoint {path}: {reason}")]
    BadCheckpoint {
        /// The checkpoint directory or file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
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
    /// burn failed to save or load a record.
    #[error("tensor record: {0}")]
    Record(String),
}

/// Result with [`TrainerError`].
pub type Result<T> = std::result::Result<T, TrainerError>;

impl TrainerError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        TrainerError::Io {
            path: path.into(),
            source,
        }
    }
}
