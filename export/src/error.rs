//! The crate's one error type.
use std::path::PathBuf;

use crate::blob::BlobError;

/// What can go wrong exporting a checkpoint or reading a blob.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExportError {
    /// The checkpoint could not be read (the trainer's error says why).
    #[error(transparent)]
    Checkpoint(#[from] microvalue_model::ModelError),
    /// The checkpoint holds something the runtime cannot run.
    #[error("checkpoint {path}: {reason}")]
    Unsupported {
        /// The checkpoint directory.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// `w8a8` needs activation ranges from data.
    #[error("mode w8a8 calibrates activation ranges on dataset states: pass --calibration DATA (the training dataset)")]
    NoCalibration,
    /// A layer that w8a8 runs in integers saw no calibration input.
    #[error("network {network}, layer {layer}: no calibration values reached it")]
    Uncalibrated {
        /// The network.
        network: String,
        /// Position of the layer.
        layer: usize,
    },
    /// A size the format cannot hold.
    #[error("{what} {value} does not fit the blob format")]
    TooLarge {
        /// What.
        what: &'static str,
        /// Its value.
        value: usize,
    },
    /// An invalid option.
    #[error("{0}")]
    BadOption(String),
    /// Writing the blob failed.
    #[error(transparent)]
    Blob(#[from] BlobError),
    /// The runtime refused a blob or an input.
    #[error("the runtime refused the blob or an input")]
    Runtime(#[from] microvalue_runtime::Error),
    /// A file could not be read or written.
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A golden-vector file could not be parsed.
    #[error("golden vectors {path}: {reason}")]
    BadVectors {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// A broken invariant of the exporter itself.
    #[error("internal error: {0}")]
    Internal(&'static str),
}

impl ExportError {
    /// An I/O error on `path`.
    pub fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        ExportError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// The crate's result type.
pub type Result<T, E = ExportError> = std::result::Result<T, E>;
