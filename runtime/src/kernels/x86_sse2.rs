//! The integer dense kernel's column groups on x86-64 with SSE2 (every
//! x86-64 CPU has it): a group's 16 weight bytes and four inputs are widened
//! to i16 lanes, and `PMADDWD` multiplies eight lane pairs and adds each pair
//! into an i32: two instructions for the group's 16 multiply-accumulates.
//! A layer's inputs are widened once ([`GroupInputs::new`]) and read by
//! every block of four rows. Every product and pair sum is exact in i32, and
//! wrapping sums are associative, so the result equals the portable loop's.
//!
//! The intrinsics are safe inside functions that enable SSE2; the calls into
//! them are `unsafe` for the compiler only: this module is compiled only
//! where the target enables SSE2.

use core::arch::x86_64::{
    __m128i, _mm_add_epi32, _mm_cmpgt_epi8, _mm_cvtsi128_si32, _mm_cvtsi32_si128, _mm_madd_epi16,
    _mm_set1_epi16, _mm_set_epi64x, _mm_setzero_si128, _mm_shuffle_epi32, _mm_sub_epi16,
    _mm_unpackhi_epi8, _mm_unpacklo_epi64, _mm_unpacklo_epi8,
};

/// Groups of a row widened once per layer: 256 inputs, 1 KiB of stack, as
/// wide as any layer of the default controllers. A longer row's further
/// groups are widened block by block.
const WIDENED_GROUPS: usize = 64;

/// A layer's whole groups of four int8 inputs, less the zero point, as the
/// group kernel reads them.
pub(super) struct GroupInputs<'a> {
    /// The first groups' four inputs as i16 lanes, twice (`PMADDWD` pairs
    /// them with two rows' weights).
    widened: [__m128i; WIDENED_GROUPS],
    /// How many of `widened` hold groups.
    count: usize,
    /// The whole groups, the widened ones first.
    x: &'a [u8],
    zero: i32,
}

impl<'a> GroupInputs<'a> {
    /// The whole groups of `x` (its length a multiple of four) less `zero`.
    #[allow(unsafe_code)]
    pub(super) fn new(x: &'a [u8], zero: i32) -> Self {
        // SAFETY: `widen_groups` needs SSE2, which this module's `cfg`
        // requires the target to enable; it reads only through safe slice
        // access.
        unsafe { widen_groups(x, zero) }
    }

    /// The block's accumulators `start` plus its whole groups: 16 weight
    /// bytes of `w` (four from each row) per four inputs.
    #[allow(unsafe_code)]
    pub(super) fn groups(&self, start: [i32; 4], w: &[u8]) -> [i32; 4] {
        // SAFETY: as in `new`.
        unsafe { groups(self, start, w) }
    }

    /// Inputs in the whole groups.
    pub(super) fn len(&self) -> usize {
        self.x.len()
    }
}

#[target_feature(enable = "sse2")]
fn widen_groups(x: &[u8], zero: i32) -> GroupInputs<'_> {
    let mut widened = [_mm_setzero_si128(); WIDENED_GROUPS];
    let count = (x.len() / 4).min(WIDENED_GROUPS);
    for (slot, x) in widened.iter_mut().zip(x.chunks_exact(4)) {
        *slot = widen_inputs(x, zero);
    }
    GroupInputs {
        widened,
        count,
        x,
        zero,
    }
}

/// A group's four inputs less `zero` as i16 lanes, twice.
#[target_feature(enable = "sse2")]
fn widen_inputs(x: &[u8], zero: i32) -> __m128i {
    // The zero point is an int8, so `x - zero` fits in i16.
    let (inputs, _) = widen(_mm_cvtsi32_si128(le_i64(x) as i32));
    _mm_sub_epi16(
        _mm_unpacklo_epi64(inputs, inputs),
        _mm_set1_epi16(zero as i16),
    )
}

#[target_feature(enable = "sse2")]
fn groups(inputs: &GroupInputs<'_>, start: [i32; 4], w: &[u8]) -> [i32; 4] {
    // Lanes (row 0: columns 0+1, 2+3; row 1: the same) and (rows 2, 3).
    let (mut rows01, mut rows23) = (_mm_setzero_si128(), _mm_setzero_si128());
    let mut madd = |w: &[u8], inputs: __m128i| {
        let (low, high) = w.split_at(8);
        let weights = _mm_set_epi64x(le_i64(high), le_i64(low));
        let (rows0_1, rows2_3) = widen(weights);
        rows01 = _mm_add_epi32(rows01, _mm_madd_epi16(rows0_1, inputs));
        rows23 = _mm_add_epi32(rows23, _mm_madd_epi16(rows2_3, inputs));
    };
    let (w_widened, w_rest) = w.split_at_checked(16 * inputs.count).unwrap_or((w, &[]));
    for (w, &x) in w_widened.chunks_exact(16).zip(&inputs.widened) {
        madd(w, x);
    }
    let x_rest = inputs.x.get(4 * inputs.count..).unwrap_or_default();
    for (w, x) in w_rest.chunks_exact(16).zip(x_rest.chunks_exact(4)) {
        madd(w, widen_inputs(x, inputs.zero));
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

/// The sixteen bytes of `v` as sign-extended i16 lanes, the low eight and
/// the high eight: each byte paired with its sign byte. The sign comes from
/// a compare with zero, so the result depends on `v` alone (pairing a byte
/// with itself and shifting leaves the compiler free to pair it with a stale
/// register instead, a dependency from one loop pass to the next).
#[target_feature(enable = "sse2")]
fn widen(v: __m128i) -> (__m128i, __m128i) {
    let sign = _mm_cmpgt_epi8(_mm_setzero_si128(), v);
    (_mm_unpacklo_epi8(v, sign), _mm_unpackhi_epi8(v, sign))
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
