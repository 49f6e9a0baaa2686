//! The crate's error type.
use std::path::PathBuf;

/// Everything that can go wrong reading, checking or using a trained model.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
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
    /// The dataset cannot describe this model.
    #[error("dataset unusable: {0}")]
    BadDataset(String),
    /// An invalid configuration or network.
    #[error("invalid configuration: {0}")]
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
}

/// Result with [`ModelError`].
pub type Result<T> = std::result::Result<T, ModelError>;

impl ModelError {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        ModelError::Io {
            path: path.into(),
            source,
        }
    }
}
