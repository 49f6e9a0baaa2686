//! microvalue model: the plain data of the pipeline, without burn. What the exporter, the
//! command line and the learners all read and write:
//!
//! * [`dataset`]: the dataset file format (`FORMAT.md` beside it);
//! * [`import`]: logged data (`.npz` with D4RL-style keys, Minari) into a dataset;
//! * [`atomic_file`]: every file written atomically (temporary, sync, rename);
//! * [`checkpoint`]: a checkpoint directory (manifest, safetensors weights, training state),
//!   specified in `checkpoint/FORMAT.md`;
//! * [`dense`]: dense layers and ReLU networks in f32;
//! * [`int8_grid`]: the per-channel int8 weight grid the exporter stores;
//! * [`widths`]: the observation, goal and action widths the learners are built for;
//! * [`dvf`]: a trained Diffusion Value Function in f32: condition, networks, samplers,
//!   rewards, Q and the action choice;
//! * [`wvf`]: a trained World Value Function: heads, inputs, composition, acting.
//!
//! The learners that produce these models are `microvalue-trainer`.
#![deny(missing_docs)]

pub mod atomic_file;
pub mod checkpoint;
pub mod dataset;
pub mod dense;
pub mod dvf;
pub mod error;
pub mod import;
pub mod int8_grid;
pub mod widths;
pub mod wvf;

pub use error::{ModelError, Result};
