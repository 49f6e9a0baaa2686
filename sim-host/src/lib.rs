//! microvalue sim-host: the Panda reach simulation, data collection and evaluation.
#![deny(missing_docs)]

pub mod dvf;
