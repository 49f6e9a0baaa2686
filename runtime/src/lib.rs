//! microvalue runtime: executes microvalue model blobs on microcontrollers.
//!
//! `#![no_std]`, no `alloc`: every capacity is a constant (see [`format`]).
//!
//! * [`format`]: the model-blob format, version 6 (`FORMAT.md` beside it specifies the
//!   bytes).
//! * [`Model::from_bytes`] validates a blob once; after that no call panics,
//!   and inference fails only on bad inputs (wrong length, NaN, infinity).
//! * [`Network`] and [`Executor`]: run a network's op sequence in one
//!   caller-owned scratch arena of [`Network::scratch_len`] bytes.
//! * [`control`]: the WVF and DVF controllers (with the K-step DDIM sampler)
//!   that act with a blob's networks.
//! * [`fixed_point`]: TFLite-Micro / CMSIS-NN requantisation arithmetic.
//!
//! ```
//! use microvalue_runtime::Model;
//! // The firmware's golden blob: networks `mix-f32`, `mix-w8`, `mix-w8a8`.
//! let blob = include_bytes!("../firmware/golden/mixed.mvb");
//! let model = Model::from_bytes(blob)?;
//! let network = model.network("mix-w8a8")?;
//! let mut scratch = [0u8; 256];
//! assert!(network.scratch_len() <= scratch.len());
//! let mut executor = network.executor(&mut scratch)?;
//! executor.set_input(0, &[0.1, -0.4, 0.0, 1.2, 0.3, -0.9, 0.5])?;
//! executor.run()?;
//! let mut tanh_out = [0.0f32; 13];
//! executor.read_output(1, &mut tanh_out)?;
//! assert!(tanh_out.iter().all(|v| v.abs() <= 1.0));
//! # Ok::<(), microvalue_runtime::Error>(())
//! ```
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

pub mod control;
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
mod point;
pub mod task;
mod validate;
pub mod wire;

pub use crc32::crc32;
pub use error::{Capacity, Error, Invalid, Result, Section};
pub use model::{Model, Points};
pub use network::{Executor, Network};
pub use point::{Point, MAX_POINT_DIM};
