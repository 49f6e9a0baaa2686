//! Peak stack use by painting: before the work, fill the free RAM below the
//! stack pointer with a pattern; afterwards, the lowest overwritten word
//! marks the deepest the stack went. Needs raw memory access, hence
//! `unsafe`, confined to this module.
#![allow(unsafe_code)]

/// The paint; a stack word rarely holds it by chance.
const PATTERN: u32 = 0xA5C3_5A3C;
/// Words left unpainted below the stack pointer of `paint` itself.
const MARGIN: usize = 64;

extern "C" {
    /// First address after .bss and .uninit (cortex-m-rt's `link.x`).
    static __sheap: u32;
    /// Initial stack pointer: the top of RAM (cortex-m-rt's `link.x`).
    static _stack_start: u32;
}

/// Only the symbols' addresses are taken, never their values.
fn bottom() -> usize {
    core::ptr::addr_of!(__sheap) as usize
}

fn top() -> usize {
    core::ptr::addr_of!(_stack_start) as usize
}

/// Paints the free RAM between the end of .bss and the current stack.
#[inline(never)]
pub fn paint() {
    let sp = cortex_m::register::msp::read() as usize;
    let end = sp - MARGIN * 4;
    let mut address = bottom();
    while address < end {
        // SAFETY: [__sheap, sp - margin) is RAM that nothing owns: no heap is
        // used, and the stack grows down from above `sp`, not yet in it.
        unsafe { core::ptr::write_volatile(address as *mut u32, PATTERN) };
        address += 4;
    }
}

/// Bytes between the top of RAM and the deepest word the stack overwrote.
pub fn peak() -> usize {
    let mut address = bottom();
    // SAFETY: reads the painted range only, word-aligned RAM.
    while address < top() && unsafe { core::ptr::read_volatile(address as *const u32) } == PATTERN {
        address += 4;
    }
    top() - address
}
