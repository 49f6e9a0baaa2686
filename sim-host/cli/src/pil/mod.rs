//! Processor in the loop: controllers running as Cortex-M4 firmware in qemu,
//! driven over the serial wire protocol (`runtime/src/WIRE.md`).
//!
//! * [`link`]: byte transports (qemu's `-serial stdio`) and the request /
//!   response exchange with timeouts, retries and resynchronisation;
//! * [`faults`]: a transport that corrupts, truncates, duplicates or drops
//!   frames, for the link's tests;
//! * [`firmware`]: builds the serial firmware around a blob and starts qemu;
//! * [`controller`]: [`controller::PilController`] (the firmware) and
//!   [`controller::InProcessController`] (the same protocol server on the
//!   host), both `Controller`s for the evaluator.

pub mod controller;
pub mod faults;
pub mod firmware;
pub mod link;
