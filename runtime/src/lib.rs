//! microvalue runtime: executes microvalue model blobs on microcontrollers.
//!
//! `#![no_std]`, no `alloc`: every capacity is a constant or a const generic.
#![cfg_attr(not(test), no_std)]
#![deny(unsafe_code)]
#![deny(missing_docs)]

pub mod task;
