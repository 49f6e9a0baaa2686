//! microvalue export: from a trained checkpoint to a model blob.
//!
//! * [`source`]: reading WVF and DVF checkpoints (manifest and safetensors weights; no burn).
//! * [`graph`] and [`networks`]: the trained networks as graphs laid out for the
//!   runtime's controllers; [`lower`]: the graphs as runtime ops in `f32`, `w8` or `w8a8`.
//! * [`probes`] and [`goals`]: calibration and held-out states, the goal set.
//! * [`export()`]: the blob, its f32 twin and the [`report`]; [`vectors`]: golden
//!   input/output vectors written beside the blob; [`inspect`]: what a blob holds.
//! * [`blob`]: the writer of model-blob format version 6 (the runtime reads it).
//! * [`quantise`]: TFLite-compatible int8 quantisation of dense layers.
//! * [`golden`]: deterministic golden kernel models for the firmware check.
#![deny(missing_docs)]

pub mod acting;
pub mod blob;
mod error;
pub mod export;
pub mod goals;
pub mod golden;
pub mod graph;
pub mod inspect;
pub mod lower;
pub mod networks;
pub mod plan;
pub mod probes;
pub mod quantise;
pub mod report;
pub mod samples;
pub mod source;
pub mod vectors;

pub use error::{ExportError, Result};
pub use export::{export, ExportOptions, Exported, PRECISION_SWEEP_BITS};
pub use lower::Mode;
