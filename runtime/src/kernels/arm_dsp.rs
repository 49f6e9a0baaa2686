//! The integer dense kernel's inner loop on Armv7E-M (Cortex-M4, M7) with the
//! DSP extension: each word of four int8 values is split by `SXTB16` into two
//! words of two 16-bit lanes (bytes 0 and 2, then 1 and 3 after `ROR #8`), and
//! `SMLAD` adds both lane products to an accumulator. Inputs are split once
//! per group of four columns for the block's four rows, with the zero point
//! taken off by `SXTAB16`. The integer sums equal the portable loop's: only
//! their association differs, and wrapping addition is associative.
//!
//! This is the runtime's only `unsafe` code: one `asm!` block, which reads
//! through pointers made from slices whose lengths it checks first.
#![allow(unsafe_code)]

use core::arch::asm;

/// One group of four columns for the four rows: four inputs split into
/// `xa = (x0, x2)`, `xb = (x1, x3)` less the zero point, then per row one
/// weight word split the same way and two dual multiply-accumulates.
macro_rules! group {
    () => {
        concat!(
            "ldr {t0}, [{x}], #4\n",
            "sxtab16 {xa}, {offset}, {t0}\n",
            "sxtab16 {xb}, {offset}, {t0}, ror #8\n",
            row!("{a0}"),
            row!("{a1}"),
            row!("{a2}"),
            row!("{a3}"),
        )
    };
}

/// One row's four weights of a group into accumulator `$acc`.
macro_rules! row {
    ($acc:literal) => {
        concat!(
            "ldr {t0}, [{w}], #4\n",
            "sxtb16 {t1}, {t0}\n",
            "sxtb16 {t0}, {t0}, ror #8\n",
            "smlad ",
            $acc,
            ", {t1}, {xa}, ",
            $acc,
            "\n",
            "smlad ",
            $acc,
            ", {t0}, {xb}, ",
            $acc,
            "\n",
        )
    };
}

/// The whole column groups of a block of four rows (`FORMAT.md`'s block
/// order): 16 weight bytes per four inputs, four from each row.
pub(super) fn groups_w8a8(start: [i32; 4], w: &[u8], x: &[u8], zero: i32) -> [i32; 4] {
    let groups = (w.len() / 16).min(x.len() / 4);
    if groups == 0 {
        return start;
    }
    // `-zero` (in -127..=128) in both 16-bit lanes: SXTAB16 adds it to each input.
    let offset = (zero.wrapping_neg() as u32 & 0xFFFF).wrapping_mul(0x0001_0001);
    let [mut a0, mut a1, mut a2, mut a3] = start;
    // SAFETY: the loop runs `groups` times, reading 4 bytes of `x` and 16 of
    // `w` per pass, and `groups` is at most `x.len() / 4` and `w.len() / 16`,
    // so every load is inside its slice. Word loads may be unaligned:
    // Armv7-M's LDR allows it (CCR.UNALIGN_TRP is left clear). The block
    // touches only the registers it names and the condition flags, and
    // neither writes memory nor uses the stack.
    unsafe {
        asm!(
            // n = groups / 2, carry = groups odd: one group alone, then pairs.
            "lsrs {n}, {n}, #1",
            "bcc 3f",
            group!(),
            "3:",
            "cmp {n}, #0",
            "beq 4f",
            "2:",
            group!(),
            group!(),
            "subs {n}, {n}, #1",
            "bne 2b",
            "4:",
            x = inout(reg) x.as_ptr() => _,
            w = inout(reg) w.as_ptr() => _,
            n = inout(reg) groups => _,
            offset = in(reg) offset,
            a0 = inout(reg) a0,
            a1 = inout(reg) a1,
            a2 = inout(reg) a2,
            a3 = inout(reg) a3,
            xa = out(reg) _,
            xb = out(reg) _,
            t0 = out(reg) _,
            t1 = out(reg) _,
            options(pure, readonly, nostack),
        );
    }
    [a0, a1, a2, a3]
}
