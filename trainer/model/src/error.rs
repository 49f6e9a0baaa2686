//! The crate's error type.
use std::path::PathBuf;

use crate::dataset::{FORMAT_VERSION, MAGIC};

/// Everything that can go wrong reading, checking or using a trained model.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// A file could not be read or written.
    #[error("{action} {path}")]
    Io {
        /// What was being done (`reading`, `writing`, ...).
        action: &'static str,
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

    /// The file [`Dataset::read`](crate::dataset::Dataset::read) read holds no readable dataset; `source` says why.
    #[error("{path}")]
    InFile {
        /// The file.
        path: PathBuf,
        /// Why its bytes were refused.
        source: Box<ModelError>,
    },
    /// The bytes do not start with [`MAGIC`]: not a microvalue dataset.
    #[error("not a microvalue dataset (first bytes {found:02x?}, expected {MAGIC:02x?})")]
    BadMagic {
        /// The first bytes found (up to 8).
        found: Vec<u8>,
    },
    /// Written by another format version; re-collect or convert it.
    #[error("dataset format version {found} is not supported (this build reads versions 1 and {FORMAT_VERSION})")]
    UnsupportedVersion {
        /// Version in the header.
        found: u32,
    },
    /// Fewer bytes than the header announces: the file was cut short.
    #[error("dataset truncated: header announces {expected} bytes, {actual} present")]
    Truncated {
        /// Bytes the header says the file holds.
        expected: u64,
        /// Bytes actually present.
        actual: u64,
    },
    /// More bytes than the header announces.
    #[error("{extra} unexpected bytes after the dataset payload")]
    TrailingBytes {
        /// How many.
        extra: u64,
    },
    /// The payload does not match its checksum: the file is corrupt.
    #[error("dataset checksum mismatch: header says {expected:#010x}, payload hashes to {actual:#010x}; the file is corrupt")]
    ChecksumMismatch {
        /// CRC-32 stored in the header.
        expected: u32,
        /// CRC-32 of the payload.
        actual: u32,
    },
    /// The payload passed its checksum but does not decode: written by a buggy writer.
    #[error("dataset payload does not decode")]
    Decode(#[from] postcard::Error),
    /// A number of the dataset is NaN or infinite: nothing can be learned from it.
    #[error("{place}: {field} is {value}; every number of a dataset must be finite")]
    NonFinite {
        /// Where: `metadata`, `episode E` or `episode E, step S`.
        place: String,
        /// The field and coordinate, e.g. `observation[2]`.
        field: String,
        /// The value found.
        value: f32,
    },
    /// A vector of the dataset has another width than its dimensions declare.
    #[error("{place}: {field} has {found} numbers where the dataset's dimensions say {expected}")]
    WrongWidth {
        /// Where: `metadata`, `episode E` or `episode E, step S`.
        place: String,
        /// The field.
        field: String,
        /// The declared width.
        expected: usize,
        /// The width found.
        found: usize,
    },
    /// A field of the dataset contradicts its metadata or another field.
    #[error("{place}: {problem}")]
    Inconsistent {
        /// Where: `metadata`, `episode E` or `episode E, step S`.
        place: String,
        /// What is wrong.
        problem: String,
    },
    /// A file being imported, or an import option, is malformed: `key` names the array or
    /// option, `problem` says what is wrong and where (episode, step).
    #[error("{key}: {problem}")]
    Import {
        /// The array (`observations`, ...) or option (`--success-distance`, ...).
        key: String,
        /// What is wrong.
        problem: String,
    },
    /// The dataset is too large for one `.npz` member (4 GiB, no zip64).
    #[error("array {name} is {bytes} bytes, more than an .npz member without zip64 can hold")]
    TooLargeForNpz {
        /// The array.
        name: &'static str,
        /// Its size.
        bytes: u64,
    },
}

/// Result with [`ModelError`].
pub type Result<T> = std::result::Result<T, ModelError>;

impl ModelError {
    /// An I/O error while `action` (`reading`, `writing`, ...) `path`.
    pub fn io(action: &'static str, path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        ModelError::Io {
            action,
            path: path.into(),
            source,
        }
    }
}
