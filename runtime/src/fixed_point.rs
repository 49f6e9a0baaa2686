//! The fixed-point requantisation of TFLite-Micro and CMSIS-NN (gemmlowp's
//! arithmetic): a real multiplier M = m * 2^shift / 2^31, with m a Q31 mantissa,
//! applied to an int32 accumulator as a doubling high multiply with rounding
//! and a rounding right shift ("double rounding", the TFLite default).
//!
//! Every function is total: no input panics or overflows in debug builds.

/// `round(a * b / 2^31)`, ties toward +infinity, saturating the one overflowing
/// case `a = b = i32::MIN` (gemmlowp `SaturatingRoundingDoublingHighMul`).
///
/// ```
/// use microvalue_runtime::fixed_point::saturating_rounding_doubling_high_mul;
/// assert_eq!(saturating_rounding_doubling_high_mul(1 << 30, 1 << 30), 1 << 29);
/// assert_eq!(saturating_rounding_doubling_high_mul(i32::MIN, i32::MIN), i32::MAX);
/// ```
pub fn saturating_rounding_doubling_high_mul(a: i32, b: i32) -> i32 {
    if a == i32::MIN && b == i32::MIN {
        return i32::MAX;
    }
    // The C reference adds 2^30 or 1 - 2^30 by the product's sign and divides
    // truncating toward zero. Both round to nearest with ties toward +infinity,
    // which is one addition and a floor shift: for a negative product with
    // |p| = q 2^31 + r, truncation gives -(q + [r > 2^30]), and so does the floor.
    // The result fits in i32 because |product| <= 2^62 without the excluded case.
    ((i64::from(a) * i64::from(b) + (1 << 30)) >> 31) as i32
}

/// `x / 2^exponent`, ties away from zero (gemmlowp `RoundingDivideByPOT`).
/// Exponents above 31 are taken as 31.
///
/// ```
/// use microvalue_runtime::fixed_point::rounding_divide_by_pot;
/// assert_eq!(rounding_divide_by_pot(5, 1), 3);
/// assert_eq!(rounding_divide_by_pot(-5, 1), -3);
/// assert_eq!(rounding_divide_by_pot(-6, 2), -2);
/// ```
pub fn rounding_divide_by_pot(x: i32, exponent: u32) -> i32 {
    let exponent = exponent.min(31);
    let mask = (1u32 << exponent).wrapping_sub(1);
    // x = (x >> e) 2^e + low with 0 <= low < 2^e. Adding half of 2^e (less one
    // for a negative x, so ties go away from zero) carries into the quotient
    // exactly when the remainder rounds up; in u32 the sum cannot overflow.
    let half = (mask + u32::from(x >= 0)) >> 1;
    let carry = (((x as u32) & mask) + half) >> exponent;
    (x >> exponent).wrapping_add(carry as i32)
}

/// TFLite's `MultiplyByQuantizedMultiplier`: `x * multiplier * 2^shift / 2^31`
/// with the two roundings above. A positive `shift` scales `x` up first; that
/// product wraps in two's complement as the C reference does on Cortex-M (a
/// validated model cannot reach it: see `Invalid::AccumulatorOverflow`).
///
/// ```
/// use microvalue_runtime::fixed_point::multiply_by_quantized_multiplier;
/// // 0.75 = (3 << 29) / 2^31.
/// assert_eq!(multiply_by_quantized_multiplier(100, 3 << 29, 0), 75);
/// assert_eq!(multiply_by_quantized_multiplier(100, 3 << 29, -1), 38);
/// ```
pub fn multiply_by_quantized_multiplier(x: i32, multiplier: i32, shift: i32) -> i32 {
    let left = shift.clamp(0, 31) as u32;
    let right = shift.wrapping_neg().clamp(0, 31) as u32;
    rounding_divide_by_pot(
        saturating_rounding_doubling_high_mul(x.wrapping_shl(left), multiplier),
        right,
    )
}
