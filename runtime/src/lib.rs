//! microvalue runtime: executes microvalue model blobs on microcontrollers.
//!
//! `#![no_std]`, no `alloc`: every capacity is a constant (see [`format`]).
//!
//! * [`format`]: the model-blob format v1 (`FORMAT.md` beside it specifies the bytes).
//! * [`Model::from_bytes`] validates a blob once; after that no call panics,
//!   and inference fails only on bad inputs (wrong length, NaN, infinity).
//! * [`Network`] and [`Executor`]: run a network's op sequence in one
//!   caller-owned scratch arena of [`Network::scratch_len`] bytes.
//! * [`fixed_point`]: TFLite-Micro / CMSIS-NN requantisation arithmetic.
#![cfg_attr(not(test), no_std)]
#![deny(unsafe_code)]
#![deny(missing_docs)]
#![cfg_attr(
    not(test),
    deny(
        clippy::indexing_slicing,
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic
    )
)]

mod crc32;
mod error;
pub mod fixed_point;
pub mod format;
#[cfg(test)]
mod kernel_tests;
mod kernels;
mod layout;
mod model;
mod network;
pub mod task;
mod validate;

pub use crc32::crc32;
pub use error::{Error, Invalid, Result, Section};
pub use model::{Model, Points};
pub use network::{Executor, Network};
