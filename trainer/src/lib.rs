//! microvalue trainer: datasets, offline WVF learners and the DVF occupancy model.
//!
//! Shared conventions every learner in this crate follows:
//!
//! * [`atomic_file`]: every file written atomically (temporary, sync, rename).
//! * [`backend`]: burn's pure-Rust `flex` CPU backend by default, burn's CUDA backend with the
//!   cargo feature `cuda`.
//! * [`mlp`]: the burn multilayer perceptron and its plain f32 twin used for acting and export.
//! * [`checkpoint`]: a checkpoint directory (JSON manifest, safetensors weights, burnpack
//!   training state) written atomically, specified in `checkpoint/FORMAT.md`.
//! * [`training`]: the training loop: progress bar, periodic checkpoints, `--resume`, and
//!   determinism (the same seed and thread count give the same weights).
//! * [`dvf`]: the Diffusion Value Function: occupancy denoiser, reward model, samplers.
//! * [`wvf`]: World Value Functions learned offline (offline DQN, discrete BCQ, continuous BCQ)
//!   and their Boolean composition.
#![deny(missing_docs)]

pub mod atomic_file;
pub mod backend;
pub mod checkpoint;
pub mod dataset;
pub mod dvf;
pub mod error;
pub mod int8_grid;
pub mod mlp;
mod nets;
pub mod progress;
pub mod training;
pub mod wvf;

pub use error::{Result, TrainerError};
