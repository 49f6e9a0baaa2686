//! What the firmware binaries share: the instruction counter, the UART,
//! stack painting and the blob region. Hardware and raw memory access
//! (`unsafe`) is confined to `uart`, `stack` and `blob`.
#![no_std]
#![deny(missing_docs)]
#![deny(unsafe_code)]

pub mod blob;
pub mod stack;
pub mod uart;

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::SYST;

/// Instructions per SysTick tick under `qemu -icount shift=0` on mps2-an386
/// (`docs/firmware.md`).
pub const INSTRUCTIONS_PER_TICK: u32 = 40;

/// SysTick as an instruction counter: a 24-bit down-counter on the core clock.
pub struct Ticks(SYST);

impl Ticks {
    /// Starts SysTick free-running from its largest reload value.
    pub fn start(mut syst: SYST) -> Self {
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(0x00FF_FFFF);
        syst.clear_current();
        syst.enable_counter();
        Ticks(syst)
    }

    /// Ticks `f` takes (less than 2^24, about 670 million instructions).
    pub fn count<T>(&self, f: impl FnOnce() -> T) -> (T, u32) {
        let start = SYST::get_current();
        let value = f();
        let end = SYST::get_current();
        (value, start.wrapping_sub(end) & 0x00FF_FFFF)
    }
}
