//! microvalue export: writing model blobs and quantising networks for them.
//!
//! * [`blob`]: the writer of model-blob format v2 (the runtime reads it).
//! * [`quantise`]: TFLite-compatible int8 quantisation of dense layers.
//! * [`golden`]: deterministic golden models and inputs for the firmware check.
#![deny(missing_docs)]

pub mod blob;
pub mod golden;
pub mod quantise;
