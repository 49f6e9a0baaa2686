//! Sine and cosine in f32 arithmetic only. libm's `sinf` and `cosf` reduce
//! and evaluate in f64, which a Cortex-M4 (single-precision FPU) runs in
//! software: about 5 KB of flash for the timestep embedding alone.
//!
//! The argument is reduced by pi/2 in three parts (Cody and Waite): the
//! first has few enough bits that `k * PI_2_HI` is exact for the quotients
//! the embedding produces, so `r = x - k pi/2` carries an error near one ulp
//! of the third part's product. Sine and cosine of `r` in [-pi/4, pi/4] are
//! the minimax polynomials of Cephes' `sinf` and `cosf` (relative error
//! below 2^-23 there), and the quadrant `k mod 4` picks which one is which
//! and its sign. Accurate to a few ulp of `|x|` up to 2^13; beyond, an f32
//! argument's own spacing is most of a radian, and the result stays in
//! [-1, 1]. A non-finite argument gives NaN.

use core::f32::consts::FRAC_2_PI;

/// pi/2 in three parts: 1.5703125 (8 significant bits), then the rest.
const PI_2_HI: f32 = 1.570_312_5;
const PI_2_MID: f32 = 4.837_513e-4;
const PI_2_LO: f32 = 7.549_79e-8;

/// `(sin x, cos x)`.
pub(crate) fn sin_cos(x: f32) -> (f32, f32) {
    if !x.is_finite() {
        return (f32::NAN, f32::NAN);
    }
    // Round half away from zero; `as` saturates, so a huge argument cannot
    // overflow (its result is then only bounded).
    let k = (x * FRAC_2_PI + 0.5f32.copysign(x)) as i32;
    let kf = k as f32;
    // Within the reduction's range |r| <= pi/4 plus rounding; past it (or
    // once `k` saturates) r could be anything, and the polynomials grow
    // without bound outside [-1, 1], so r is held there.
    let r = (((x - kf * PI_2_HI) - kf * PI_2_MID) - kf * PI_2_LO).clamp(-1.0, 1.0);
    let z = r * r;
    let sin = ((-1.951_529_6e-4 * z + 8.332_161e-3) * z - 1.666_665_5e-1) * z * r + r;
    let cos = ((2.443_315_7e-5 * z - 1.388_731_6e-3) * z + 4.166_664_6e-2) * z * z - 0.5 * z + 1.0;
    match k & 3 {
        0 => (sin, cos),
        1 => (cos, -sin),
        2 => (-sin, -cos),
        _ => (-cos, sin),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agrees_with_f64_across_the_embeddings_arguments() {
        // Every argument from 0 to 1000 in steps of 1/64 (the embedding's
        // t * frequency for t < 1000) and their negatives.
        let mut worst = 0.0f64;
        for i in -64_000..=64_000 {
            let x = i as f32 / 64.0;
            let (s, c) = sin_cos(x);
            let x64 = f64::from(x);
            let error = (f64::from(s) - x64.sin())
                .abs()
                .max((f64::from(c) - x64.cos()).abs());
            worst = worst.max(error / x64.abs().max(1.0));
        }
        // An f32 is within 2^-24 of its value; the reduction adds about one
        // ulp of |x| and the polynomial one of the result.
        assert!(worst < 2.0 * f64::from(f32::EPSILON), "{worst:e}");
    }

    #[test]
    fn is_bounded_everywhere_and_nan_where_undefined() {
        for x in [1e6f32, -3e9, f32::MAX, f32::MIN, 1e-30, 0.0, -0.0] {
            let (s, c) = sin_cos(x);
            assert!(s.abs() <= 1.0 && c.abs() <= 1.0, "{x}: {s} {c}");
        }
        for x in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let (s, c) = sin_cos(x);
            assert!(s.is_nan() && c.is_nan(), "{x}");
        }
    }
}
