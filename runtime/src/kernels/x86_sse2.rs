//! The integer dense kernel's column groups on x86-64 with SSE2 (every
//! x86-64 CPU has it): a group's 16 weight bytes and four inputs are widened
//! to i16 lanes, and `PMADDWD` multiplies eight lane pairs and adds each pair
//! into an i32: two instructions for the group's 16 multiply-accumulates.
//! Every product and pair sum is exact in i32, and wrapping sums are
//! associative, so the result equals the portable loop's.
//!
//! The intrinsics are safe inside functions that enable SSE2; the one call
//! into them, in [`groups_w8a8`], is `unsafe` for the compiler only: this
//! module is compiled only where the target enables SSE2.

use core::arch::x86_64::{
    __m128i, _mm_add_epi32, _mm_cvtsi128_si32, _mm_cvtsi32_si128, _mm_madd_epi16, _mm_set1_epi16,
    _mm_set_epi64x, _mm_shuffle_epi32, _mm_srai_epi16, _mm_sub_epi16, _mm_unpackhi_epi8,
    _mm_unpacklo_epi64, _mm_unpacklo_epi8,
};

/// The whole column groups of a block of four rows: 16 weight bytes (four
/// from each row) per four inputs, as many groups as `x` has.
#[allow(unsafe_code)]
pub(super) fn groups_w8a8(start: [i32; 4], w: &[u8], x: &[u8], zero: i32) -> [i32; 4] {
    // SAFETY: `groups` needs SSE2, which this module's `cfg` requires the
    // target to enable; it reads only through safe slice access.
    unsafe { groups(start, w, x, zero) }
}

#[target_feature(enable = "sse2")]
fn groups(start: [i32; 4], w: &[u8], x: &[u8], zero: i32) -> [i32; 4] {
    // The zero point is an int8, so `x - zero` fits in i16.
    let zero = _mm_set1_epi16(zero as i16);
    // Lanes (row 0: columns 0+1, 2+3; row 1: the same) and (rows 2, 3).
    let (mut rows01, mut rows23) = (_mm_set1_epi16(0), _mm_set1_epi16(0));
    for (w, x) in w.chunks_exact(16).zip(x.chunks_exact(4)) {
        let (low, high) = w.split_at(8);
        let weights = _mm_set_epi64x(le_i64(high), le_i64(low));
        let inputs = widen(_mm_cvtsi32_si128(le_i64(x) as i32));
        // Columns 0-3 twice, less the zero point.
        let inputs = _mm_sub_epi16(_mm_unpacklo_epi64(inputs, inputs), zero);
        rows01 = _mm_add_epi32(rows01, _mm_madd_epi16(widen(weights), inputs));
        rows23 = _mm_add_epi32(rows23, _mm_madd_epi16(widen_high(weights), inputs));
    }
    let [a, b] = pair_sums(rows01);
    let [c, d] = pair_sums(rows23);
    let [s0, s1, s2, s3] = start;
    [
        s0.wrapping_add(a),
        s1.wrapping_add(b),
        s2.wrapping_add(c),
        s3.wrapping_add(d),
    ]
}

/// Up to eight little-endian bytes (zeros past the slice's end) as an i64.
fn le_i64(bytes: &[u8]) -> i64 {
    let mut word = [0u8; 8];
    for (slot, &byte) in word.iter_mut().zip(bytes) {
        *slot = byte;
    }
    i64::from_le_bytes(word)
}

/// The low eight bytes as sign-extended i16 lanes: each byte paired with
/// itself, then shifted down arithmetically.
#[target_feature(enable = "sse2")]
fn widen(v: __m128i) -> __m128i {
    _mm_srai_epi16::<8>(_mm_unpacklo_epi8(v, v))
}

/// [`widen`] of the high eight bytes.
#[target_feature(enable = "sse2")]
fn widen_high(v: __m128i) -> __m128i {
    _mm_srai_epi16::<8>(_mm_unpackhi_epi8(v, v))
}

/// `[l0 + l1, l2 + l3]` of four i32 lanes, wrapping.
#[target_feature(enable = "sse2")]
fn pair_sums(v: __m128i) -> [i32; 2] {
    [
        _mm_cvtsi128_si32(v).wrapping_add(_mm_cvtsi128_si32(_mm_shuffle_epi32::<0b01>(v))),
        _mm_cvtsi128_si32(_mm_shuffle_epi32::<0b10>(v))
            .wrapping_add(_mm_cvtsi128_si32(_mm_shuffle_epi32::<0b11>(v))),
    ]
}
