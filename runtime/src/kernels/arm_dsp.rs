//! The dense kernels on Armv7E-M (Cortex-M4, M7): integer ones with the DSP
//! extension, and on cores with the FPU ([`block8_f32`]) the f32 one.
//!
//! Multiply-accumulate: each word of four int8 values is split by `SXTB16`
//! into two words of two 16-bit lanes (bytes 0 and 2, then 1 and 3 after
//! `ROR #8`), and `SMLAD` adds both lane products to an accumulator. Inputs are
//! split once per group of four columns for the block's four rows, with the
//! zero point taken off by `SXTAB16`. The integer sums equal the portable
//! loop's: only their association differs, and wrapping addition is
//! associative.
//!
//! Requantisation ([`blocks_w8a8`]): the arithmetic of the portable
//! `W8A8Params::requantize`, with the four outputs of a block clamped
//! together by `SSUB8` / `SEL` and stored as one word. The loop over blocks
//! runs inside the asm, so a block costs its multiply-accumulates, about 19
//! instructions per output and about 35 of bookkeeping.
//!
//! With `x86_sse2.rs`, this is the runtime's `unsafe` code: three `asm!`
//! blocks, which read and write through pointers made from slices whose
//! lengths are checked first. The two integer ones keep the same registers for the same roles (the macros below
//! name them): r0 inputs, r1 weights, r2 group count, r3 the zero point's
//! offset, r4 r5 r8 r9 the four accumulators, r10 r11 split inputs, r12 and
//! lr scratch.
#![allow(unsafe_code)]

use core::arch::asm;
use core::mem::offset_of;

use super::{W8A8Params, W8A8Weights};

/// One group of four columns for the four rows: four inputs split into
/// `xa = (x0, x2)` (r10), `xb = (x1, x3)` (r11) less the zero point, then per
/// row one weight word split the same way and two dual multiply-accumulates.
macro_rules! group {
    () => {
        concat!(
            "ldr r12, [r0], #4\n",
            "sxtab16 r10, r3, r12\n",
            "sxtab16 r11, r3, r12, ror #8\n",
            row!("r4"),
            row!("r5"),
            row!("r8"),
            row!("r9"),
        )
    };
}

/// One row's four weights of a group into accumulator `$acc`.
macro_rules! row {
    ($acc:literal) => {
        concat!(
            "ldr r12, [r1], #4\n",
            "sxtb16 lr, r12\n",
            "sxtb16 r12, r12, ror #8\n",
            "smlad ",
            $acc,
            ", lr, r10, ",
            $acc,
            "\n",
            "smlad ",
            $acc,
            ", r12, r11, ",
            $acc,
            "\n",
        )
    };
}

/// The r2 whole column groups of a block: one group alone when r2 is odd,
/// then pairs. The groups set no flags, so `beq` still reads `lsrs`'s.
macro_rules! groups {
    () => {
        concat!(
            "lsrs r2, r2, #1\n",
            "bcc 3f\n",
            group!(),
            "3:\n",
            "beq 4f\n",
            "2:\n",
            group!(),
            group!(),
            "subs r2, r2, #1\n",
            "bne 2b\n",
            "4:\n",
        )
    };
}

/// The r2 tail columns of one row into `$acc`: weights from r1 onwards,
/// inputs at r0 (the row's first tail input), r10 the column.
macro_rules! tail_row {
    ($acc:literal) => {
        concat!(
            "mov r10, #0\n",
            "6:\n",
            "ldrsb r12, [r1], #1\n",
            "ldrsb lr, [r0, r10]\n",
            "sxtah lr, lr, r3\n",
            "mla ",
            $acc,
            ", r12, lr, ",
            $acc,
            "\n",
            "add r10, r10, #1\n",
            "cmp r10, r2\n",
            "bne 6b\n",
        )
    };
}

/// `$acc` requantised to int8, TFLite's `MultiplyByQuantizedMultiplier`
/// with the output zero point added and saturated to [-128, 127]: the next
/// multiplier from r0, shift from r1, output zero point in r2; r3 and
/// r10-r12, lr scratch.
macro_rules! requantize {
    ($acc:literal) => {
        concat!(
            "ldr r3, [r0], #4\n",
            "ldrsb r10, [r1], #1\n",
            // left = clamp(shift, 0, 31); right = left - shift (validated
            // shifts lie in -31..=30, so right is clamp(-shift, 0, 31)).
            "usat r11, #5, r10\n",
            "lsl ",
            $acc,
            ", ",
            $acc,
            ", r11\n",
            "sub r10, r11, r10\n",
            // Doubling high multiply: (p + 2^30) >> 31 of p = acc m, which
            // is p >> 31 plus bit 30 of p (TST's carry out of LSL #2).
            // Multipliers are validated non-negative, so the saturating
            // case acc = m = i32::MIN cannot occur.
            "smull ",
            $acc,
            ", r3, ",
            $acc,
            ", r3\n",
            "lsl r3, r3, #1\n",
            "tst ",
            $acc,
            ", ",
            $acc,
            ", lsl #2\n",
            "adc ",
            $acc,
            ", r3, ",
            $acc,
            ", lsr #31\n",
            // Rounding divide by 2^right, ties away from zero: with
            // t = -1 << right, the remainder is acc & !t and the quotient
            // goes up when the remainder reaches 2^(right-1) + 1 for a
            // negative acc, 2^(right-1) otherwise (1 and 1 for right 0).
            "mvn r11, #0\n",
            "lsl r11, r11, r10\n",
            "bic r12, ",
            $acc,
            ", r11\n",
            "lsr lr, ",
            $acc,
            ", #31\n",
            "sub lr, lr, r11, asr #1\n",
            "asr ",
            $acc,
            ", ",
            $acc,
            ", r10\n",
            "cmp r12, lr\n",
            "adc ",
            $acc,
            ", ",
            $acc,
            ", #0\n",
            "qadd ",
            $acc,
            ", ",
            $acc,
            ", r2\n",
            "ssat ",
            $acc,
            ", #8, ",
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
    let [mut a0, mut a1, mut a2, mut a3] = start;
    // SAFETY: the loop runs `groups` times, reading 4 bytes of `x` and 16 of
    // `w` per pass, and `groups` is at most `x.len() / 4` and `w.len() / 16`,
    // so every load is inside its slice. Word loads may be unaligned:
    // Armv7-M's LDR allows it (CCR.UNALIGN_TRP is left clear). The block
    // touches only the registers it names and the condition flags, and
    // neither writes memory nor uses the stack.
    unsafe {
        asm!(
            groups!(),
            inout("r0") x.as_ptr() => _,
            inout("r1") w.as_ptr() => _,
            inout("r2") groups => _,
            in("r3") zero_offset(zero),
            inout("r4") a0,
            inout("r5") a1,
            inout("r8") a2,
            inout("r9") a3,
            out("r10") _,
            out("r11") _,
            out("r12") _,
            out("lr") _,
            options(pure, readonly, nostack),
        );
    }
    [a0, a1, a2, a3]
}

/// `-zero` (in -127..=128) in both 16-bit lanes: `SXTAB16` adds it to each
/// input, `SXTAH` to one.
fn zero_offset(zero: i32) -> u32 {
    (zero.wrapping_neg() as u32 & 0xFFFF).wrapping_mul(0x0001_0001)
}

/// What the layer loop reads, and the pointers it advances block by block;
/// the asm addresses the fields by their offsets.
#[repr(C)]
struct Cursor {
    x: *const u8,
    groups: usize,
    offset: u32,
    tail: usize,
    weights: *const u8,
    bias: *const u8,
    multipliers: *const u8,
    shifts: *const u8,
    out: *mut u8,
    end: *mut u8,
    output_zero: i32,
    /// The activation bounds, each in all four bytes (`LDRD` reads both).
    bounds: [u32; 2],
    /// r6, which Rust reserves, kept here while the loop holds the cursor in it.
    saved_r6: u32,
}

/// The outputs of an integer-only layer that fill whole blocks of four:
/// `y.len() / 4` blocks (fewer if a slice is short), each its four rows'
/// sums from the bias, the whole groups and the tail columns, requantised
/// and written as one word; returns how many outputs it wrote.
pub(super) fn blocks_w8a8(
    x: &[u8],
    y: &mut [u8],
    layer: W8A8Weights<'_>,
    params: W8A8Params,
) -> usize {
    let row_len = x.len();
    let blocks = [
        y.len() / 4,
        layer.weights.len() / row_len.saturating_mul(4).max(1),
        layer.bias.len() / 16,
        layer.multipliers.len() / 16,
        layer.shifts.len() / 4,
    ]
    .into_iter()
    .fold(usize::MAX, usize::min);
    if blocks == 0 || row_len == 0 {
        return 0;
    }
    let four = |v: i8| u32::from_ne_bytes([v as u8; 4]);
    let mut cursor = Cursor {
        x: x.as_ptr(),
        groups: row_len / 4,
        offset: zero_offset(i32::from(params.input_zero_point)),
        tail: row_len % 4,
        weights: layer.weights.as_ptr(),
        bias: layer.bias.as_ptr(),
        multipliers: layer.multipliers.as_ptr(),
        shifts: layer.shifts.as_ptr(),
        out: y.as_mut_ptr(),
        end: y.as_mut_ptr().wrapping_add(4 * blocks),
        output_zero: i32::from(params.output_zero_point),
        bounds: [four(params.activation_min), four(params.activation_max)],
        saved_r6: 0,
    };
    // SAFETY: the loop runs `blocks` times (until `out` reaches `end`). A
    // block reads `x`'s `row_len` bytes, `4 row_len` bytes of weights, 16 of
    // bias, 16 of multipliers and 4 of shifts, and writes 4 bytes of `y`,
    // each from where the previous block stopped; `blocks` is at most each
    // slice's length over that amount, so every access is inside its slice
    // (single-word loads and stores may be unaligned on Armv7-M,
    // CCR.UNALIGN_TRP clear; `LDRD` reads only the word-aligned `Cursor`).
    // The asm writes memory only there and in `cursor`, uses no stack, and
    // restores r6 before it ends; every other register it changes is
    // declared.
    unsafe {
        asm!(
            "str r6, [r0, #{saved}]",
            "mov r6, r0",
            "5:",
            "ldr r0, [r6, #{x}]",
            "ldr r1, [r6, #{weights}]",
            "ldr r3, [r6, #{offset}]",
            "ldr r10, [r6, #{bias}]",
            "ldr r4, [r10], #4",
            "ldr r5, [r10], #4",
            "ldr r8, [r10], #4",
            "ldr r9, [r10], #4",
            "str r10, [r6, #{bias}]",
            "ldr r2, [r6, #{groups}]",
            groups!(),
            "ldr r2, [r6, #{tail}]",
            "cmp r2, #0",
            "beq 7f",
            tail_row!("r4"),
            tail_row!("r5"),
            tail_row!("r8"),
            tail_row!("r9"),
            "7:",
            "str r1, [r6, #{weights}]",
            "ldr r0, [r6, #{multipliers}]",
            "ldr r1, [r6, #{shifts}]",
            "ldr r2, [r6, #{zero}]",
            requantize!("r4"),
            requantize!("r5"),
            requantize!("r8"),
            requantize!("r9"),
            "str r0, [r6, #{multipliers}]",
            "str r1, [r6, #{shifts}]",
            // Bytes (r4, r5, r8, r9) in one word, then each byte clamped to
            // the bounds: SSUB8 sets a GE flag per byte, SEL picks by it.
            "pkhbt r4, r4, r8, lsl #16",
            "pkhbt r5, r5, r9, lsl #16",
            "uxtb16 r4, r4",
            "uxtb16 r5, r5",
            "orr r4, r4, r5, lsl #8",
            "ldrd r10, r11, [r6, #{bounds}]",
            "ssub8 r12, r4, r10",
            "sel r4, r4, r10",
            "ssub8 r12, r11, r4",
            "sel r4, r4, r11",
            "ldr lr, [r6, #{out}]",
            "str r4, [lr], #4",
            "str lr, [r6, #{out}]",
            "ldr r12, [r6, #{end}]",
            "cmp lr, r12",
            "bne 5b",
            "ldr r6, [r6, #{saved}]",
            saved = const offset_of!(Cursor, saved_r6),
            x = const offset_of!(Cursor, x),
            weights = const offset_of!(Cursor, weights),
            offset = const offset_of!(Cursor, offset),
            bias = const offset_of!(Cursor, bias),
            groups = const offset_of!(Cursor, groups),
            tail = const offset_of!(Cursor, tail),
            multipliers = const offset_of!(Cursor, multipliers),
            shifts = const offset_of!(Cursor, shifts),
            zero = const offset_of!(Cursor, output_zero),
            bounds = const offset_of!(Cursor, bounds),
            out = const offset_of!(Cursor, out),
            end = const offset_of!(Cursor, end),
            inout("r0") &mut cursor => _,
            out("r1") _,
            out("r2") _,
            out("r3") _,
            out("r4") _,
            out("r5") _,
            out("r8") _,
            out("r9") _,
            out("r10") _,
            out("r11") _,
            out("r12") _,
            out("lr") _,
            options(nostack),
        );
    }
    4 * blocks
}

/// Two consecutive f32 words at `$ptr`, unaligned (`LDR` allows it, `VLDR`
/// does not), into single-precision registers `$a` and `$b` by one `VMOV`.
#[cfg(target_abi = "eabihf")]
macro_rules! f32_pair {
    ($ptr:literal, $a:literal, $b:literal) => {
        concat!(
            "ldr r12, [",
            $ptr,
            "], #4\n",
            "ldr lr, [",
            $ptr,
            "], #4\n",
            "vmov ",
            $a,
            ", ",
            $b,
            ", r12, lr\n",
        )
    };
}

/// `$acc += $w * $x`, the product rounded before the sum.
#[cfg(target_abi = "eabihf")]
macro_rules! vmla {
    ($acc:literal, $w:literal, $x:literal) => {
        concat!("vmla.f32 ", $acc, ", ", $w, ", ", $x, "\n")
    };
}

/// Four rows' four weights of a group (row pointers `$r0`-`$r3`) into
/// s12-s27, then `acc += w * x` for accumulators `$a0`-`$a3`, column after
/// column, the rows interleaved so no `VMLA` waits on the one before.
#[cfg(target_abi = "eabihf")]
macro_rules! f32_quad {
    ($r0:literal, $r1:literal, $r2:literal, $r3:literal,
     $a0:literal, $a1:literal, $a2:literal, $a3:literal) => {
        concat!(
            f32_pair!($r0, "s12", "s13"),
            f32_pair!($r0, "s14", "s15"),
            f32_pair!($r1, "s16", "s17"),
            f32_pair!($r1, "s18", "s19"),
            f32_pair!($r2, "s20", "s21"),
            f32_pair!($r2, "s22", "s23"),
            f32_pair!($r3, "s24", "s25"),
            f32_pair!($r3, "s26", "s27"),
            vmla!($a0, "s12", "s8"),
            vmla!($a1, "s16", "s8"),
            vmla!($a2, "s20", "s8"),
            vmla!($a3, "s24", "s8"),
            vmla!($a0, "s13", "s9"),
            vmla!($a1, "s17", "s9"),
            vmla!($a2, "s21", "s9"),
            vmla!($a3, "s25", "s9"),
            vmla!($a0, "s14", "s10"),
            vmla!($a1, "s18", "s10"),
            vmla!($a2, "s22", "s10"),
            vmla!($a3, "s26", "s10"),
            vmla!($a0, "s15", "s11"),
            vmla!($a1, "s19", "s11"),
            vmla!($a2, "s23", "s11"),
            vmla!($a3, "s27", "s11"),
        )
    };
}

/// The bias words at `[r12]` into `$a`-`$d`, two by two through r3 and r4.
#[cfg(target_abi = "eabihf")]
macro_rules! f32_bias4 {
    ($from:literal, $a:literal, $b:literal, $c:literal, $d:literal) => {
        concat!(
            "ldr r3, [r12, #",
            $from,
            "]\n",
            "ldr r4, [r12, #",
            $from,
            " + 4]\n",
            "vmov ",
            $a,
            ", ",
            $b,
            ", r3, r4\n",
            "ldr r3, [r12, #",
            $from,
            " + 8]\n",
            "ldr r4, [r12, #",
            $from,
            " + 12]\n",
            "vmov ",
            $c,
            ", ",
            $d,
            ", r3, r4\n",
        )
    };
}

/// `$a`-`$d` into the words at `[r12]`, two by two through r2 and r3.
#[cfg(target_abi = "eabihf")]
macro_rules! f32_store4 {
    ($to:literal, $a:literal, $b:literal, $c:literal, $d:literal) => {
        concat!(
            "vmov r2, r3, ",
            $a,
            ", ",
            $b,
            "\n",
            "str r2, [r12, #",
            $to,
            "]\n",
            "str r3, [r12, #",
            $to,
            " + 4]\n",
            "vmov r2, r3, ",
            $c,
            ", ",
            $d,
            "\n",
            "str r2, [r12, #",
            $to,
            " + 8]\n",
            "str r3, [r12, #",
            $to,
            " + 12]\n",
        )
    };
}

/// The asm of [`block8_f32`] (`f32_block!(8, ...)`) and [`block4_f32`]
/// (`f32_block!(4, ...)`): the bias from r12 into s0-s7, the row pointers
/// from r1 by the row length in r11, per group of four columns the inputs
/// and each quad of rows ([`f32_quad`]), then the sums to the address in lr;
/// one operand list for both.
#[cfg(target_abi = "eabihf")]
macro_rules! f32_block {
    (8, $x:expr, $weights:expr, $bias:expr, $out:expr) => {
        f32_block!(
            @asm $x, $weights, $bias, $out,
            [
                f32_bias4!("0", "s0", "s1", "s2", "s3"),
                f32_bias4!("16", "s4", "s5", "s6", "s7"),
                "add r2, r1, r11\nadd r3, r2, r11\nadd r4, r3, r11\nadd r5, r4, r11",
                "add r8, r5, r11\nadd r9, r8, r11\nadd r10, r9, r11",
            ],
            [
                f32_quad!("r1", "r2", "r3", "r4", "s0", "s1", "s2", "s3"),
                f32_quad!("r5", "r8", "r9", "r10", "s4", "s5", "s6", "s7"),
            ],
            [
                f32_store4!("0", "s0", "s1", "s2", "s3"),
                f32_store4!("16", "s4", "s5", "s6", "s7"),
            ]
        )
    };
    (4, $x:expr, $weights:expr, $bias:expr, $out:expr) => {
        f32_block!(
            @asm $x, $weights, $bias, $out,
            [
                f32_bias4!("0", "s0", "s1", "s2", "s3"),
                "add r2, r1, r11\nadd r3, r2, r11\nadd r4, r3, r11",
            ],
            [f32_quad!("r1", "r2", "r3", "r4", "s0", "s1", "s2", "s3"),],
            [f32_store4!("0", "s0", "s1", "s2", "s3"),]
        )
    };
    (@asm $x:expr, $weights:expr, $bias:expr, $out:expr,
     [$($setup:tt)*], [$($quads:tt)*], [$($store:tt)*]) => {
        asm!(
            "vmov s31, lr",
            $($setup)*
            "lsrs r11, r11, #4",
            "beq 3f",
            "2:",
            f32_pair!("r0", "s8", "s9"),
            f32_pair!("r0", "s10", "s11"),
            $($quads)*
            "subs r11, r11, #1",
            "bne 2b",
            "3:",
            "vmov r12, s31",
            $($store)*
            inout("r0") $x.as_ptr() => _,
            inout("r1") $weights.as_ptr() => _,
            out("r2") _,
            out("r3") _,
            out("r4") _,
            out("r5") _,
            out("r8") _,
            out("r9") _,
            out("r10") _,
            inout("r11") $x.len() => _,
            inout("r12") $bias.as_ptr() => _,
            inout("lr") $out.as_mut_ptr() => _,
            out("s0") _, out("s1") _, out("s2") _, out("s3") _,
            out("s4") _, out("s5") _, out("s6") _, out("s7") _,
            out("s8") _, out("s9") _, out("s10") _, out("s11") _,
            out("s12") _, out("s13") _, out("s14") _, out("s15") _,
            out("s16") _, out("s17") _, out("s18") _, out("s19") _,
            out("s20") _, out("s21") _, out("s22") _, out("s23") _,
            out("s24") _, out("s25") _, out("s26") _, out("s27") _,
            out("s31") _,
            options(nostack),
        )
    };
}

/// Eight f32 outputs from the whole groups of four columns of `x`:
/// `out_k = bias_k + sum_c w_kc x_c`, where row k starts at byte `k x.len()`
/// of `weights`. Per group the inputs go into s8-s11 once for the eight rows,
/// then the rows four at a time ([`f32_quad`]). `VMLA` rounds the product
/// before the sum, as the portable `acc + w * x` does, and each row's terms
/// go in column order, so the sums are the portable loop's bit for bit. Per
/// 32 multiply-accumulates: 6 instructions for the inputs, 48 for the
/// weights, 32 `VMLA`, 2 for the loop. Nothing is written when `weights` is
/// shorter than the rows.
#[cfg(target_abi = "eabihf")]
#[inline(never)] // one copy however many layers call it
pub(super) fn block8_f32(x: &[u8], weights: &[u8], bias: &[u8; 32], out: &mut [u8; 32]) {
    if x.len().saturating_mul(8) > weights.len() {
        return;
    }
    // SAFETY: the loop runs `x.len() / 16` times (not at all for zero),
    // reading 16 bytes of `x` and of each row per pass; the eight rows lie in
    // `weights[..8 x.len()]`, inside `weights` by the check above. It reads 32
    // bytes of `bias` and writes 32 of `out`. Word accesses may be unaligned
    // (Armv7-M's LDR and STR allow it); no VLDR or VSTR is used, which would
    // fault. `out`'s address waits in s31 while lr is scratch. The block
    // writes memory only in `out`, touches only the registers it names and
    // the flags, and uses no stack.
    unsafe {
        f32_block!(8, x, weights, bias, out);
    }
}

/// [`block8_f32`] for four rows (a layer's last block when its outputs are
/// 4 mod 8): 48 instructions per 16 multiply-accumulates.
#[cfg(target_abi = "eabihf")]
#[inline(never)] // one copy however many layers call it
pub(super) fn block4_f32(x: &[u8], weights: &[u8], bias: &[u8; 16], out: &mut [u8; 16]) {
    if x.len().saturating_mul(4) > weights.len() {
        return;
    }
    // SAFETY: as in `block8_f32`, for four rows in `weights[..4 x.len()]`,
    // 16 bytes of `bias` and 16 of `out`.
    unsafe {
        f32_block!(4, x, weights, bias, out);
    }
}

/// `sqrt(x)` by the FPU's `VSQRT.F32`. IEEE 754 rounds a square root
/// correctly, as libm's software `sqrtf` does, so the bits are the host's;
/// the instruction saves that routine's flash.
#[cfg(target_abi = "eabihf")]
pub(super) fn sqrtf(x: f32) -> f32 {
    let root: u32;
    // SAFETY: register moves and one FPU operation on s0, which is declared;
    // no memory, no stack.
    unsafe {
        asm!(
            "vmov s0, {x}",
            "vsqrt.f32 s0, s0",
            "vmov {root}, s0",
            x = in(reg) x.to_bits(),
            root = lateout(reg) root,
            out("s0") _,
            options(pure, nomem, nostack),
        );
    }
    f32::from_bits(root)
}
