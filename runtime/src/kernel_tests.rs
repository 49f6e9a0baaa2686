//! Every kernel against a plain scalar reference: f64 for the float ops with
//! the tolerance stated beside each test, and for the integer-only path an
//! independent integer reference written from the TFLite quantisation spec
//! (exact agreement). Lengths start at 1 and include odd ones.

use proptest::prelude::*;

use crate::fixed_point::{
    multiply_by_quantized_multiplier, rounding_divide_by_pot, saturating_rounding_doubling_high_mul,
};
use crate::format::Activation;
use crate::kernels::{self, f32s, W8A8Params, W8A8Weights};

const EPS: f64 = f32::EPSILON as f64;

/// An f64 reference of an f32 kernel's function.
type Reference = fn(f64) -> f64;

fn bytes_of(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn floats(bytes: &[u8]) -> Vec<f32> {
    f32s(bytes).collect()
}

/// `len` values in [-amplitude, amplitude].
fn values(len: usize, amplitude: f32) -> impl Strategy<Value = Vec<f32>> {
    proptest::collection::vec(-amplitude..=amplitude, len)
}

/// A dense problem: (in, out, weights, bias, x).
fn dense_case() -> impl Strategy<Value = (usize, usize, Vec<f32>, Vec<f32>, Vec<f32>)> {
    (1usize..24, 1usize..24).prop_flat_map(|(n_in, n_out)| {
        (
            Just(n_in),
            Just(n_out),
            values(n_in * n_out, 1.0),
            values(n_out, 1.0),
            values(n_in, 3.0),
        )
    })
}

/// Sequential f32 summation of n terms errs by at most about n eps times the
/// sum of magnitudes (Higham); twice that, plus one rounding, is the bound.
fn summation_tolerance(n: usize, magnitude: f64) -> f64 {
    2.0 * (n as f64 + 1.0) * EPS * magnitude + f64::from(f32::MIN_POSITIVE)
}

proptest! {
    #[test]
    fn dense_f32_matches_f64((n_in, n_out, w, b, x) in dense_case()) {
        let mut y = vec![0u8; n_out * 4];
        kernels::dense_f32(&bytes_of(&x), &mut y, &bytes_of(&w), &bytes_of(&b));
        for (j, got) in floats(&y).into_iter().enumerate() {
            let row = &w[j * n_in..(j + 1) * n_in];
            let terms = row.iter().zip(&x).map(|(&w, &x)| f64::from(w) * f64::from(x));
            let exact = f64::from(b[j]) + terms.clone().sum::<f64>();
            let magnitude = f64::from(b[j]).abs() + terms.map(f64::abs).sum::<f64>();
            let tolerance = summation_tolerance(n_in, magnitude);
            prop_assert!((f64::from(got) - exact).abs() <= tolerance, "{got} vs {exact}");
        }
    }

    /// FORMAT.md: each f32 sum runs in index order from the bias, so the
    /// kernel (four rows at a time or one) equals the plain loop bit for bit.
    #[test]
    fn dense_f32_sums_in_index_order((n_in, n_out, w, b, x) in dense_case()) {
        let mut y = vec![0u8; n_out * 4];
        kernels::dense_f32(&bytes_of(&x), &mut y, &bytes_of(&w), &bytes_of(&b));
        for (j, got) in floats(&y).into_iter().enumerate() {
            let row = &w[j * n_in..(j + 1) * n_in];
            let expected = row.iter().zip(&x).fold(b[j], |acc, (&w, &x)| acc + w * x);
            prop_assert_eq!(got.to_bits(), expected.to_bits());
        }
    }

    /// The weight-only sum runs in index order from 0, then scale and bias.
    #[test]
    fn dense_w8_sums_in_index_order(
        (n_in, n_out, w, b, x) in dense_case(),
        scale_seed in 0.001f32..0.05,
    ) {
        let q: Vec<i8> = w.iter().map(|&w| (w * 127.0).round() as i8).collect();
        let scales: Vec<f32> = (0..n_out).map(|j| scale_seed * (j as f32 + 1.0)).collect();
        let q_bytes: Vec<u8> = q.iter().map(|&q| q as u8).collect();
        let mut y = vec![0u8; n_out * 4];
        kernels::dense_w8(&bytes_of(&x), &mut y, &q_bytes, &bytes_of(&scales), &bytes_of(&b));
        for (j, got) in floats(&y).into_iter().enumerate() {
            let row = &q[j * n_in..(j + 1) * n_in];
            let sum = row.iter().zip(&x).fold(0.0f32, |acc, (&q, &x)| acc + f32::from(q) * x);
            prop_assert_eq!(got.to_bits(), (scales[j] * sum + b[j]).to_bits());
        }
    }

    #[test]
    fn dense_w8_matches_f64(
        (n_in, n_out, w, b, x) in dense_case(),
        scale_seed in 0.001f32..0.05,
    ) {
        let q: Vec<i8> = w.iter().map(|&w| (w * 127.0).round() as i8).collect();
        let scales: Vec<f32> = (0..n_out).map(|j| scale_seed * (j as f32 + 1.0)).collect();
        let q_bytes: Vec<u8> = q.iter().map(|&q| q as u8).collect();
        let mut y = vec![0u8; n_out * 4];
        kernels::dense_w8(&bytes_of(&x), &mut y, &q_bytes, &bytes_of(&scales), &bytes_of(&b));
        for (j, got) in floats(&y).into_iter().enumerate() {
            let row = &q[j * n_in..(j + 1) * n_in];
            let terms = row.iter().zip(&x).map(|(&q, &x)| f64::from(q) * f64::from(x));
            let scale = f64::from(scales[j]);
            let exact = scale * terms.clone().sum::<f64>() + f64::from(b[j]);
            let magnitude = scale * terms.map(f64::abs).sum::<f64>() + f64::from(b[j]).abs();
            let tolerance = summation_tolerance(n_in + 2, magnitude);
            prop_assert!((f64::from(got) - exact).abs() <= tolerance, "{got} vs {exact}");
        }
    }

    /// libm's f32 exp, log1p and tanh are within 1-2 ulp; each activation
    /// composes at most three such steps and two roundings: 8 ulp relative,
    /// with an absolute floor of 1e-30 for results near zero.
    #[test]
    fn activations_match_f64(x in values(33, 30.0)) {
        let functions: [(Activation, Reference); 4] = [
            (Activation::Relu, |x| x.max(0.0)),
            (Activation::Silu, |x| x / (1.0 + (-x).exp())),
            (Activation::Mish, |x| x * x.exp().ln_1p().tanh()),
            (Activation::Tanh, f64::tanh),
        ];
        for (function, reference) in functions {
            let mut y = bytes_of(&x);
            kernels::activation_in_place(function, &mut y);
            for (got, &x) in floats(&y).into_iter().zip(&x) {
                let exact = reference(f64::from(x));
                let tolerance = 8.0 * EPS * exact.abs() + 1e-30;
                prop_assert!(
                    (f64::from(got) - exact).abs() <= tolerance,
                    "{function:?}({x}) = {got}, f64 gives {exact}"
                );
            }
        }
    }

    /// Normalisation divides by the standard deviation, so the error of the
    /// f32 mean and variance (each a sum of n terms) is amplified by
    /// |x - mean| / std, and the rounding of `x - mean` itself (about eps (|x| + |mean|))
    /// by 1 / std, which dominates when the spread is small against the values:
    /// 4 (n + 4) eps |gain| (1 + (|x - mean| + |x| + |mean|) / std), plus eps |bias|.
    #[test]
    fn layer_norm_matches_f64(
        x in (1usize..40).prop_flat_map(|n| values(n, 5.0)),
        gain_seed in -2.0f32..2.0,
        bias_seed in -1.0f32..1.0,
    ) {
        let n = x.len();
        let gain: Vec<f32> = (0..n).map(|i| gain_seed + 0.01 * i as f32).collect();
        let bias: Vec<f32> = (0..n).map(|i| bias_seed - 0.02 * i as f32).collect();
        let epsilon = 1e-5f32;
        let mut y = bytes_of(&x);
        kernels::layer_norm(&mut y, &bytes_of(&gain), &bytes_of(&bias), epsilon);
        let xs: Vec<f64> = x.iter().map(|&v| f64::from(v)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
        let std = (var + f64::from(epsilon)).sqrt();
        for (i, got) in floats(&y).into_iter().enumerate() {
            let normalised = (xs[i] - mean) / std;
            let exact = normalised * f64::from(gain[i]) + f64::from(bias[i]);
            let spread = (xs[i].abs() + mean.abs()) / std;
            let tolerance = 4.0 * (n as f64 + 4.0) * EPS * f64::from(gain[i]).abs()
                * (1.0 + normalised.abs() + spread)
                + EPS * f64::from(bias[i]).abs();
            prop_assert!((f64::from(got) - exact).abs() <= tolerance, "{got} vs {exact}");
        }
    }

    /// One f32 addition is correctly rounded: exact agreement.
    #[test]
    fn add_is_the_rounded_f64_sum(pair in (1usize..50).prop_flat_map(|n| (values(n, 1e6), values(n, 1e6)))) {
        let (x, y0) = pair;
        let mut y = bytes_of(&y0);
        kernels::add_in_place(&bytes_of(&x), &mut y);
        for ((got, &a), &b) in floats(&y).into_iter().zip(&x).zip(&y0) {
            prop_assert_eq!(got, (f64::from(a) + f64::from(b)) as f32);
        }
    }

    /// The f32 argument t f_i carries a few ulp of relative error, which sin
    /// and cos turn into an absolute error of about that times |t f_i|:
    /// 8 eps max(1, |t f_i|).
    #[test]
    fn timestep_embedding_matches_f64(t in 0.0f32..1000.0, half in 1usize..17) {
        let mut y = vec![0u8; half * 8];
        let max_period = 10_000.0f32;
        kernels::timestep_embedding(t, &mut y, max_period);
        let y = floats(&y);
        for i in 0..half {
            let frequency = (-(f64::from(max_period)).ln() * i as f64 / half as f64).exp();
            let argument = f64::from(t) * frequency;
            let tolerance = 8.0 * EPS * argument.abs().max(1.0);
            prop_assert!((f64::from(y[i]) - argument.sin()).abs() <= tolerance);
            prop_assert!((f64::from(y[half + i]) - argument.cos()).abs() <= tolerance);
        }
    }

    /// TFLite quantises with an f32 division and round-half-away: exact.
    #[test]
    fn quantize_matches_tflite_rule(
        x in (1usize..40).prop_flat_map(|n| values(n, 10.0)),
        scale in 0.001f32..0.2,
        zero_point in any::<i8>(),
    ) {
        let mut q = vec![0u8; x.len()];
        kernels::quantize(&bytes_of(&x), &mut q, scale, zero_point);
        for (&got, &x) in q.iter().zip(&x) {
            let rounded = f64::from(x / scale).round() + f64::from(zero_point);
            prop_assert_eq!(got as i8, rounded.clamp(-128.0, 127.0) as i8);
        }
    }

    /// `(q - zp) * scale` is one correctly rounded product: exact.
    #[test]
    fn dequantize_matches_f64(
        q in proptest::collection::vec(any::<i8>(), 1..40),
        scale in 0.001f32..0.2,
        zero_point in any::<i8>(),
    ) {
        let bytes: Vec<u8> = q.iter().map(|&v| v as u8).collect();
        let mut y = vec![0u8; q.len() * 4];
        kernels::dequantize(&bytes, &mut y, scale, zero_point);
        for (got, &q) in floats(&y).into_iter().zip(&q) {
            let exact = (f64::from(q) - f64::from(zero_point)) * f64::from(scale);
            prop_assert_eq!(got, exact as f32);
        }
    }
}

/// The TFLite quantisation spec, written independently of the runtime: a
/// real multiplier `M = multiplier / 2^31 * 2^shift` is applied as
/// `round_half_up(acc' * multiplier / 2^31)` (saturating) followed by a
/// division by `2^-shift` rounding half away from zero, where `acc'` is
/// `acc * 2^shift` for positive shifts (wrapping to 32 bits as int32 does).
mod tflite_reference {
    pub fn high_mul(a: i32, b: i32) -> i32 {
        let doubled = 2 * i128::from(a) * i128::from(b);
        let rounded = (doubled + (1i128 << 31)).div_euclid(1i128 << 32);
        rounded.clamp(i128::from(i32::MIN), i128::from(i32::MAX)) as i32
    }

    pub fn divide_by_pot(x: i32, exponent: u32) -> i32 {
        if exponent == 0 {
            return x;
        }
        let divisor = 1i64 << exponent;
        let (quotient, remainder) = (i64::from(x) / divisor, i64::from(x) % divisor);
        let away = 2 * remainder.abs() >= divisor;
        (quotient + if away { i64::from(x.signum()) } else { 0 }) as i32
    }

    pub fn requantize(acc: i32, multiplier: i32, shift: i32) -> i32 {
        let scaled = if shift > 0 {
            (i64::from(acc) << shift) as i32
        } else {
            acc
        };
        divide_by_pot(high_mul(scaled, multiplier), (-shift).max(0) as u32)
    }

    /// TFLite-Micro fully connected, per channel, int8 in and out.
    #[allow(clippy::too_many_arguments)]
    pub fn fully_connected(
        x: &[i8],
        input_zero_point: i8,
        weights: &[i8],
        bias: &[i32],
        multipliers: &[i32],
        shifts: &[i8],
        output_zero_point: i8,
        (activation_min, activation_max): (i8, i8),
    ) -> Vec<i8> {
        let rows = weights.chunks(x.len());
        rows.zip(bias)
            .zip(multipliers.iter().zip(shifts))
            .map(|((row, &b), (&m, &s))| {
                let acc: i64 = i64::from(b)
                    + row
                        .iter()
                        .zip(x)
                        .map(|(&w, &x)| i64::from(w) * (i64::from(x) - i64::from(input_zero_point)))
                        .sum::<i64>();
                let acc = i32::try_from(acc).expect("test cases stay in int32");
                let out =
                    i64::from(requantize(acc, m, i32::from(s))) + i64::from(output_zero_point);
                out.clamp(i64::from(activation_min), i64::from(activation_max)) as i8
            })
            .collect()
    }
}

#[test]
fn requantisation_known_values() {
    // 0.75 * 100 = 75; 0.375 * 100 = 37.5 -> 38 and -37.5 -> -38 (ties away
    // from zero in the shift); 0.5 * 1 = 0.5 -> 1 but 0.5 * -1 = -0.5 -> 0
    // (ties up in the high multiply).
    assert_eq!(multiply_by_quantized_multiplier(100, 3 << 29, 0), 75);
    assert_eq!(multiply_by_quantized_multiplier(100, 3 << 29, -1), 38);
    assert_eq!(multiply_by_quantized_multiplier(-100, 3 << 29, -1), -38);
    assert_eq!(multiply_by_quantized_multiplier(1, 1 << 30, 0), 1);
    assert_eq!(multiply_by_quantized_multiplier(-1, 1 << 30, 0), 0);
    assert_eq!(
        saturating_rounding_doubling_high_mul(i32::MIN, i32::MIN),
        i32::MAX
    );
    assert_eq!(rounding_divide_by_pot(i32::MIN, 31), -1);
    assert_eq!(rounding_divide_by_pot(i32::MAX, 31), 1);
}

/// For each position of FORMAT.md's block order, the row-major index of the
/// weight stored there, written from the specification's wording.
fn block_order_sources(n_in: usize, n_out: usize) -> impl Iterator<Item = usize> {
    let groups = n_in / 4;
    let whole_blocks = n_out / 4;
    let block = move |b: usize| {
        let rows = move || 4 * b..4 * b + 4;
        let body = (0..groups).flat_map(move |g| {
            rows().flat_map(move |r| (4 * g..4 * g + 4).map(move |c| r * n_in + c))
        });
        let tail = rows().flat_map(move |r| (4 * groups..n_in).map(move |c| r * n_in + c));
        body.chain(tail)
    };
    (0..whole_blocks)
        .flat_map(block)
        .chain(4 * whole_blocks * n_in..n_out * n_in)
}

#[test]
fn block_order_follows_format_example() {
    // FORMAT.md: in = 5, out = 4 is w00..w03, w10..w13, w20..w23, w30..w33, w04, w14, w24, w34.
    let order: Vec<usize> = block_order_sources(5, 4).collect();
    let expected = [
        0, 1, 2, 3, 5, 6, 7, 8, 10, 11, 12, 13, 15, 16, 17, 18, 4, 9, 14, 19,
    ];
    assert_eq!(order, expected);
}

proptest! {
    #[test]
    fn high_mul_matches_spec(a in any::<i32>(), b in any::<i32>()) {
        prop_assert_eq!(saturating_rounding_doubling_high_mul(a, b), tflite_reference::high_mul(a, b));
    }

    #[test]
    fn divide_by_pot_matches_spec(x in any::<i32>(), exponent in 0u32..=31) {
        prop_assert_eq!(rounding_divide_by_pot(x, exponent), tflite_reference::divide_by_pot(x, exponent));
    }

    #[test]
    fn requantize_matches_spec(acc in any::<i32>(), multiplier in 0i32..=i32::MAX, shift in -31i32..=30) {
        prop_assert_eq!(
            multiply_by_quantized_multiplier(acc, multiplier, shift),
            tflite_reference::requantize(acc, multiplier, shift)
        );
    }

    #[test]
    fn dense_w8a8_matches_tflite_reference(
        // Long rows too: the x86-64 kernel widens the first 256 inputs once per layer and
        // any further ones block by block.
        (n_in, n_out) in prop_oneof![(1usize..40, 1usize..24), (250usize..300, 1usize..9)],
        seed in proptest::collection::vec(any::<i8>(), 300 * 9 + 300),
        bias_scale in 0i32..2000,
        multiplier in (1i32 << 30)..i32::MAX,
        shift in -12i32..=1,
        zero_points in (any::<i8>(), any::<i8>()),
        clamp in (any::<i8>(), any::<i8>()),
    ) {
        let weights: Vec<i8> = seed.iter().take(n_in * n_out).map(|&w| w.max(-127)).collect();
        let x: Vec<i8> = seed.iter().rev().take(n_in).copied().collect();
        let bias: Vec<i32> = (0..n_out).map(|j| (j as i32 - 5) * bias_scale).collect();
        let multipliers: Vec<i32> = (0..n_out).map(|j| multiplier - (j as i32) * 1000).collect();
        let shifts: Vec<i8> = (0..n_out).map(|j| (shift - (j % 3) as i32) as i8).collect();
        let (activation_min, activation_max) = (clamp.0.min(clamp.1), clamp.0.max(clamp.1));
        let expected = tflite_reference::fully_connected(
            &x, zero_points.0, &weights, &bias, &multipliers, &shifts, zero_points.1,
            (activation_min, activation_max),
        );
        let as_bytes = |v: &[i8]| v.iter().map(|&q| q as u8).collect::<Vec<u8>>();
        let (bias_bytes, multiplier_bytes): (Vec<u8>, Vec<u8>) = (
            bias.iter().flat_map(|b| b.to_le_bytes()).collect(),
            multipliers.iter().flat_map(|m| m.to_le_bytes()).collect(),
        );
        let blocked: Vec<i8> = block_order_sources(n_in, n_out).map(|i| weights[i]).collect();
        let (weight_bytes, shift_bytes) = (as_bytes(&blocked), as_bytes(&shifts));
        let layer = W8A8Weights {
            weights: &weight_bytes,
            bias: &bias_bytes,
            multipliers: &multiplier_bytes,
            shifts: &shift_bytes,
        };
        let params = W8A8Params {
            input_zero_point: zero_points.0,
            output_zero_point: zero_points.1,
            activation_min,
            activation_max,
        };
        let mut y = vec![0u8; n_out];
        kernels::dense_w8a8(&as_bytes(&x), &mut y, layer, params);
        prop_assert_eq!(as_bytes(&expected), y);
    }

    #[test]
    fn dense_w8a8_to_f32_is_the_exact_sum_scaled(
        // Long rows too: the x86-64 kernel widens the first 256 inputs once per layer and
        // any further ones block by block.
        (n_in, n_out) in prop_oneof![(1usize..40, 1usize..24), (250usize..300, 1usize..9)],
        seed in proptest::collection::vec(any::<i8>(), 300 * 9 + 300),
        zero_point in any::<i8>(),
        scale in 1e-4f32..1.0,
    ) {
        let weights: Vec<i8> = seed.iter().take(n_in * n_out).map(|&w| w.max(-127)).collect();
        let x: Vec<i8> = seed.iter().rev().take(n_in).copied().collect();
        let scales: Vec<f32> = (0..n_out).map(|j| scale * (1.0 + j as f32 / 8.0)).collect();
        let bias: Vec<f32> = (0..n_out).map(|j| j as f32 * 0.25 - 1.0).collect();
        // The sum is exact in i64 and fits in i32, so the kernel's f32 epilogue
        // (one conversion, one multiply, one add) is reproduced bit for bit.
        let expected: Vec<f32> = weights
            .chunks(n_in)
            .zip(scales.iter().zip(&bias))
            .map(|(row, (&s, &b))| {
                let acc: i64 = row
                    .iter()
                    .zip(&x)
                    .map(|(&w, &q)| i64::from(w) * (i64::from(q) - i64::from(zero_point)))
                    .sum();
                s * acc as i32 as f32 + b
            })
            .collect();
        let as_bytes = |v: &[i8]| v.iter().map(|&q| q as u8).collect::<Vec<u8>>();
        let f32_bytes = |v: &[f32]| v.iter().flat_map(|f| f.to_le_bytes()).collect::<Vec<u8>>();
        let blocked: Vec<i8> = block_order_sources(n_in, n_out).map(|i| weights[i]).collect();
        let mut y = vec![0u8; 4 * n_out];
        kernels::dense_w8a8_to_f32(
            &as_bytes(&x),
            &mut y,
            &as_bytes(&blocked),
            (&f32_bytes(&scales), &f32_bytes(&bias)),
            zero_point,
        );
        let got: Vec<f32> = f32s(&y).collect();
        prop_assert_eq!(
            got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            expected.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
    }
}

/// The f32 tanh on a dense grid through both of its forms and the switch
/// between them: within 4 ulp of f64 (the series rounds a few times; the
/// difference from 1 amplifies the exponential's 1 ulp by at most
/// `2 / tanh(1/4)` near the switch, and is exact itself).
#[test]
fn tanh_is_within_4_ulp_across_its_forms() {
    for i in -40_000..=40_000 {
        let x = i as f32 / 4_000.0;
        let mut y = bytes_of(&[x]);
        kernels::activation_in_place(Activation::Tanh, &mut y);
        let (got, exact) = (f64::from(floats(&y)[0]), f64::from(x).tanh());
        assert!(
            (got - exact).abs() <= 4.0 * EPS * exact.abs(),
            "tanh({x}) = {got}, not {exact}"
        );
    }
}
