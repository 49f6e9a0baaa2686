//! microvalue trainer: datasets, offline WVF learners and the DVF occupancy model.
#![deny(missing_docs)]

pub mod dataset;
pub mod dvf;
