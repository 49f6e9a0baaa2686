//! Processor in the loop: controllers running as Cortex-M4 firmware in qemu,
//! driven over the serial wire protocol (`runtime/src/WIRE.md`).
//!
//! * [`link`]: byte transports (qemu's `-serial stdio`) and the request /
//!   response exchange with timeouts, retries and resynchronisation;
//! * [`faults`]: a transport that corrupts, truncates, duplicates or drops
//!   frames, for the link's tests;
//! * [`firmware`]: builds the serial firmware and starts it in qemu with a
//!   blob in its flash region;
//! * [`policy`]: [`policy::PilPolicy`] (the firmware) and
//!   [`policy::InProcessPolicy`] (the same protocol server on the
//!   host), both `Policy`s for the evaluator.

pub mod faults;
pub mod firmware;
pub mod link;
pub mod policy;
