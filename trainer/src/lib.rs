//! microvalue trainer: the offline WVF learners and the DVF's occupancy model, in burn. What
//! they produce (datasets, checkpoints, the f32 networks) is plain data in `microvalue-model`,
//! which reads and acts with it without burn.
//!
//! Shared conventions every learner in this crate follows:
//!
//! * [`backend`]: burn's pure-Rust `flex` CPU backend by default, burn's CUDA backend with the
//!   cargo feature `cuda`.
//! * [`mlp`]: the burn multilayer perceptron, and its f32 twin as a `microvalue-model` network.
//! * [`weight_grid`]: training on the int8 weight grid (quantisation-aware training).
//! * [`training`]: the one training loop: progress bar, periodic checkpoints (the layout of
//!   `microvalue-model`'s `checkpoint`), `--resume`, and determinism (the same seed and thread
//!   count give the same weights).
//! * [`dvf`]: the Diffusion Value Function: occupancy denoiser, reward model, samplers.
//! * [`wvf`]: World Value Functions learned offline (offline DQN, discrete BCQ, continuous BCQ)
//!   and their Boolean composition.
#![deny(missing_docs)]

pub mod backend;
pub mod dvf;
pub mod error;
pub mod mlp;
mod nets;
pub mod progress;
pub mod training;
pub mod weight_grid;
pub mod wvf;

pub use error::{Result, TrainerError};
