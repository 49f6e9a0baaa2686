//! Stack use by painting: fill a window of free RAM below the stack pointer
//! with a pattern, run the work, and find the lowest overwritten word. Needs
//! raw memory access, hence `unsafe`, confined to this module.
#![allow(unsafe_code)]

/// The paint; a stack word rarely holds it by chance.
const PATTERN: u32 = 0xA5C3_5A3C;
/// Bytes left unpainted just below the stack pointer, for the calls that
/// start the work: the smallest use this can report.
const MARGIN: usize = 32;
/// Bytes painted below that; a deeper use reports as this much.
const WINDOW: usize = 64 * 1024;

extern "C" {
    /// First address after .bss and .uninit (cortex-m-rt's `link.x`).
    static __sheap: u32;
}

/// The lowest address the window may reach: the end of .bss. Only the
/// symbol's address is taken, never its value.
fn floor() -> usize {
    core::ptr::addr_of!(__sheap) as usize
}

/// Runs `work`; returns its value and the bytes of stack it used below
/// this function's frame (at most the 64 KiB window plus the margin).
#[inline(never)]
pub fn measure<T>(work: impl FnOnce() -> T) -> (T, usize) {
    // Painting happens in this frame (the loop calls nothing), so only
    // `work` and what it calls can overwrite the paint.
    let sp = cortex_m::register::msp::read() as usize;
    let top = sp - MARGIN;
    let low = top.saturating_sub(WINDOW).max(floor());
    let mut address = low;
    while address < top {
        // SAFETY: the window lies between the end of .bss and the stack
        // pointer: RAM that nothing owns (no heap is used, and the stack
        // grows down from above `sp`, not yet in it).
        unsafe { core::ptr::write_volatile(address as *mut u32, PATTERN) };
        address += 4;
    }
    let value = work();
    let mut address = low;
    // SAFETY: reads the painted window only, word-aligned RAM.
    while address < top && unsafe { core::ptr::read_volatile(address as *const u32) } == PATTERN {
        address += 4;
    }
    (value, sp - address)
}
