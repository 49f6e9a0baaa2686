//! End-to-end and cross-crate tests live in `tests/tests/`; this library holds
//! what several of them share.
#![deny(missing_docs)]

pub mod controller_blobs;
pub mod firmware;
pub mod pil;
