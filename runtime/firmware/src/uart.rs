//! UART0 of mps2-an386 (an ARM CMSDK APB UART at 0x4000_4000), polled:
//! with qemu's `-serial stdio` its bytes are the host's stdin and stdout,
//! `0x00` included. Register access is volatile, hence `unsafe`, confined
//! to this module.
#![allow(unsafe_code)]

const BASE: usize = 0x4000_4000;
const DATA: usize = BASE;
const STATE: usize = BASE + 0x4;
const CTRL: usize = BASE + 0x8;
const BAUDDIV: usize = BASE + 0x10;
/// STATE: the transmit buffer is full.
const TX_FULL: u32 = 1 << 0;
/// STATE: the receive buffer holds a byte.
const RX_FULL: u32 = 1 << 1;
/// CTRL: transmitter and receiver enabled.
const TX_RX_ENABLE: u32 = 0b11;

fn read(register: usize) -> u32 {
    // SAFETY: `register` is one of the UART0 registers above, a valid,
    // aligned MMIO address on the MPS2-AN386 board; reads have no side effects
    // beyond the UART's own (DATA pops the received byte).
    unsafe { core::ptr::read_volatile(register as *const u32) }
}

fn write(register: usize, value: u32) {
    // SAFETY: as in `read`; writes go to the UART's registers only.
    unsafe { core::ptr::write_volatile(register as *mut u32, value) }
}

/// UART0, enabled for sending and receiving.
pub struct Uart(());

impl Uart {
    /// Enables UART0 (the divider is the smallest the CMSDK UART accepts;
    /// qemu ignores the rate).
    pub fn enable() -> Self {
        write(BAUDDIV, 16);
        write(CTRL, TX_RX_ENABLE);
        Uart(())
    }

    /// Waits for and returns the next received byte.
    pub fn read_byte(&mut self) -> u8 {
        while read(STATE) & RX_FULL == 0 {}
        read(DATA) as u8
    }

    /// Sends `bytes`, waiting whenever the transmit buffer is full.
    pub fn write_all(&mut self, bytes: &[u8]) {
        for &byte in bytes {
            while read(STATE) & TX_FULL != 0 {}
            write(DATA, u32::from(byte));
        }
    }
}
