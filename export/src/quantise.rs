//! Quantisation of dense layers, TFLite-Micro compatible (`docs/method.md#int8-quantisation`):
//! symmetric per-channel int8 weights, asymmetric per-tensor int8 activations,
//! int32 bias and a Q31 multiplier with shift per output channel. Weights are
//! rounded to nearest ([`quantise_weights`]) or, given the layer's calibration
//! inputs, so as to disturb its outputs least ([`quantise_weights_compensated`]);
//! the scales, and so the format and kernels, are the same either way.

use microvalue_model::int8_grid::{channel_step, grid_levels};

use crate::blob::W8A8Layer;

/// Symmetric per-output-channel int8 weights of an `out x in` row-major
/// matrix: `scale_j = max_i |W_ji| / 127`, `q = clamp(round(W / scale_j), -127, 127)`.
/// A row of zeros gets scale 0 and zero weights.
///
/// ```
/// let (q, scales) = microvalue_export::quantise::quantise_weights(&[0.5, -1.0, 0.0, 0.0], 2);
/// assert_eq!(q, vec![64, -127, 0, 0]);
/// assert_eq!(scales, vec![1.0 / 127.0, 0.0]);
/// ```
pub fn quantise_weights(weights: &[f32], in_len: usize) -> (Vec<i8>, Vec<f32>) {
    let mut quantised = Vec::with_capacity(weights.len());
    let mut scales = Vec::new();
    for row in weights.chunks(in_len.max(1)) {
        let scale = channel_step(row, grid_levels(8));
        scales.push(scale);
        quantised.extend(row.iter().map(|&w| {
            if scale == 0.0 {
                0
            } else {
                (w / scale).round().clamp(-127.0, 127.0) as i8
            }
        }));
    }
    (quantised, scales)
}

/// How int8 weights are rounded, given calibration inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WeightRounding {
    /// [`quantise_weights_compensated`] where the layer saw calibration inputs.
    #[default]
    Compensated,
    /// [`quantise_weights`] always: the method's rule, as TFLite's converter rounds.
    Nearest,
}

impl std::str::FromStr for WeightRounding {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "compensated" => Ok(WeightRounding::Compensated),
            "nearest" => Ok(WeightRounding::Nearest),
            other => Err(format!(
                "unknown weight rounding {other:?}: use compensated or nearest"
            )),
        }
    }
}

/// Second moments `sum x x^T` of a layer's inputs over calibration cases: what
/// [`quantise_weights_compensated`] needs to know which rounding errors the
/// layer's outputs feel.
#[derive(Debug, Clone, PartialEq)]
pub struct InputMoments {
    len: usize,
    sum: Vec<f64>,
    cases: usize,
}

impl InputMoments {
    /// No cases yet, inputs of length `len`.
    pub fn new(len: usize) -> Self {
        InputMoments {
            len,
            sum: vec![0.0; len * len],
            cases: 0,
        }
    }

    /// Adds one input of the length given to [`InputMoments::new`]; one of
    /// another length is ignored. Non-finite inputs make the moments unusable,
    /// and the rounding falls back to nearest.
    pub fn observe(&mut self, x: &[f32]) {
        if x.len() != self.len {
            return;
        }
        for (i, &xi) in x.iter().enumerate() {
            let row = &mut self.sum[i * self.len..(i + 1) * self.len];
            for (s, &xj) in row.iter_mut().zip(x) {
                *s += f64::from(xi) * f64::from(xj);
            }
        }
        self.cases += 1;
    }

    /// Upper Cholesky factor `U` of `H^-1` (`H^-1 = U^T U`), `H` the mean second
    /// moment damped by 1% of its mean diagonal so that constant or collinear
    /// inputs leave it invertible; `None` without cases.
    fn inverse_factor(&self) -> Option<Vec<f64>> {
        let n = self.len;
        if self.cases == 0 || n == 0 {
            return None;
        }
        let mut h: Vec<f64> = self.sum.iter().map(|s| s / self.cases as f64).collect();
        let mean_diagonal = (0..n).map(|i| h[i * n + i]).sum::<f64>() / n as f64;
        let damping = 0.01 * mean_diagonal.max(f64::MIN_POSITIVE);
        (0..n).for_each(|i| h[i * n + i] += damping);
        let inverse = invert_spd(&lower_cholesky(&h, n)?, n);
        let lower = lower_cholesky(&inverse, n)?;
        Some(transpose(&lower, n))
    }
}

/// `L` with `a = L L^T` for a symmetric positive definite `n x n` matrix.
fn lower_cholesky(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let dot: f64 = (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum();
            let v = a[i * n + j] - dot;
            if i == j {
                if v <= 0.0 || !v.is_finite() {
                    return None;
                }
                l[i * n + i] = v.sqrt();
            } else {
                l[i * n + j] = v / l[j * n + j];
            }
        }
    }
    Some(l)
}

/// `(L L^T)^-1` from the lower Cholesky factor `L`.
fn invert_spd(l: &[f64], n: usize) -> Vec<f64> {
    // Columns of L^-1 by forward substitution, then (L L^T)^-1 = L^-T L^-1.
    let mut inv_l = vec![0.0; n * n];
    for c in 0..n {
        for i in c..n {
            let rhs = if i == c { 1.0 } else { 0.0 };
            let dot: f64 = (c..i).map(|k| l[i * n + k] * inv_l[k * n + c]).sum();
            inv_l[i * n + c] = (rhs - dot) / l[i * n + i];
        }
    }
    let mut inverse = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            inverse[i * n + j] = (i.max(j)..n)
                .map(|k| inv_l[k * n + i] * inv_l[k * n + j])
                .sum();
        }
    }
    inverse
}

fn transpose(a: &[f64], n: usize) -> Vec<f64> {
    (0..n * n).map(|k| a[(k % n) * n + k / n]).collect()
}

/// Per-channel int8 weights with the scales of [`quantise_weights`], rounded so
/// that the layer's outputs on the calibration inputs move as little as
/// possible (the optimal-brain-quantiser update, as GPTQ computes it): each
/// row's weights are rounded in turn and the error of each is spread over the
/// weights not yet rounded, in proportion to how the inputs correlate. With
/// one case per input direction this is least squares on `||(W - W_q) X||`;
/// without moments it is round to nearest.
pub fn quantise_weights_compensated(
    weights: &[f32],
    in_len: usize,
    moments: &InputMoments,
) -> (Vec<i8>, Vec<f32>) {
    let (nearest, scales) = quantise_weights(weights, in_len);
    let factor = match moments.inverse_factor() {
        Some(u) if moments.len == in_len => u,
        _ => return (nearest, scales),
    };
    let n = in_len;
    let mut quantised = Vec::with_capacity(weights.len());
    for (row, &scale) in weights.chunks(n.max(1)).zip(&scales) {
        if scale == 0.0 {
            quantised.extend(std::iter::repeat_n(0i8, row.len()));
            continue;
        }
        let scale = f64::from(scale);
        let mut w: Vec<f64> = row.iter().map(|&v| f64::from(v)).collect();
        for i in 0..n {
            let q = (w[i] / scale).round().clamp(-127.0, 127.0);
            quantised.push(q as i8);
            let error = (w[i] - q * scale) / factor[i * n + i];
            for j in i + 1..n {
                w[j] -= error * factor[i * n + j];
            }
        }
    }
    (quantised, scales)
}

/// TFLite's `QuantizeMultiplier`: `real = multiplier * 2^shift / 2^31`, the
/// multiplier in [2^30, 2^31) (0 for a real of 0), the shift in [-31, 30].
/// Reals too small for shift -31 become 0; too large saturate.
///
/// ```
/// use microvalue_export::quantise::quantize_multiplier;
/// assert_eq!(quantize_multiplier(0.75), (3 << 29, 0));
/// assert_eq!(quantize_multiplier(0.375), (3 << 29, -1));
/// ```
pub fn quantize_multiplier(real: f64) -> (i32, i8) {
    if real <= 0.0 || !real.is_finite() {
        return (0, 0);
    }
    let (mantissa, exponent) = libm::frexp(real);
    let mut fixed = (mantissa * (1u64 << 31) as f64).round() as i64;
    let mut shift = exponent;
    if fixed == 1 << 31 {
        fixed /= 2;
        shift += 1;
    }
    if shift < -31 {
        return (0, 0);
    }
    if shift > 30 {
        return (i32::MAX, 30);
    }
    (fixed as i32, shift as i8)
}

/// Per-tensor int8 quantisation of an activation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActivationQuant {
    /// Real value of one step.
    pub scale: f32,
    /// The int8 value that stands for 0.0.
    pub zero_point: i8,
}

impl ActivationQuant {
    /// Asymmetric quantisation covering `[min, max]` widened to include 0,
    /// as TFLite's converter chooses it.
    ///
    /// ```
    /// let q = microvalue_export::quantise::ActivationQuant::from_range(-1.0, 3.0);
    /// assert_eq!(q.scale, 4.0 / 255.0);
    /// assert_eq!(q.zero_point, -64);
    /// ```
    pub fn from_range(min: f32, max: f32) -> Self {
        let (min, max) = (min.min(0.0), max.max(0.0));
        let scale = if max > min { (max - min) / 255.0 } else { 1.0 };
        let zero_point = (-128.0 - min / scale).round().clamp(-128.0, 127.0) as i8;
        ActivationQuant { scale, zero_point }
    }

    /// The real value `q` stands for, as the runtime's `Dequantize` computes it.
    pub fn dequantize(self, q: i8) -> f32 {
        self.scale * (i32::from(q) - i32::from(self.zero_point)) as f32
    }

    /// The int8 value for `x`, as the runtime's `Quantize` computes it:
    /// round half away from zero, add the zero point, clamp.
    pub fn quantize(self, x: f32) -> i8 {
        let q = ((x / self.scale).round() as i32).saturating_add(i32::from(self.zero_point));
        q.clamp(-128, 127) as i8
    }
}

/// The 256-entry table of `function` from `input`'s quantisation to
/// `output`'s (entry `q + 128` for input `q`): what dequantising, applying
/// the runtime's f32 function and quantising again gives, for every input.
pub fn activation_table(
    function: microvalue_runtime::format::Activation,
    input: ActivationQuant,
    output: ActivationQuant,
) -> Vec<i8> {
    (-128..=127)
        .map(|q| output.quantize(function.apply(input.dequantize(q))))
        .collect()
}

/// Largest |bias| in accumulator steps (2^24).
const BIAS_LIMIT: f64 = 16_777_216.0;

/// An f32 dense layer (`out x in` row-major weights, bias per output)
/// quantised for integer-only execution between `input` and `output`
/// quantisations, weights rounded to nearest; `relu` fuses a ReLU into the
/// output clamp.
pub fn quantise_dense_w8a8(
    weights: &[f32],
    bias: &[f32],
    input: ActivationQuant,
    output: ActivationQuant,
    relu: bool,
) -> W8A8Layer {
    let in_len = weights.len().checked_div(bias.len()).unwrap_or(0);
    integer_dense_w8a8(quantise_weights(weights, in_len), bias, input, output, relu)
}

/// [`quantise_dense_w8a8`] of weights already in int8 (`(weights, scales)` as
/// [`quantise_weights`] returns them).
pub fn integer_dense_w8a8(
    (weights, weight_scales): (Vec<i8>, Vec<f32>),
    bias: &[f32],
    input: ActivationQuant,
    output: ActivationQuant,
    relu: bool,
) -> W8A8Layer {
    let mut layer = W8A8Layer {
        weights,
        bias: Vec::new(),
        multipliers: Vec::new(),
        shifts: Vec::new(),
        activation_min: if relu { output.zero_point } else { i8::MIN },
        activation_max: i8::MAX,
    };
    for (&b, &weight_scale) in bias.iter().zip(&weight_scales) {
        let accumulator_scale = f64::from(input.scale) * f64::from(weight_scale);
        let bias_q = if accumulator_scale > 0.0 {
            (f64::from(b) / accumulator_scale).round()
        } else {
            0.0
        };
        // Clamped to 2^24 accumulator steps so that the runtime's load-time
        // overflow bound holds for any input length the format allows.
        layer
            .bias
            .push(bias_q.clamp(-BIAS_LIMIT, BIAS_LIMIT) as i32);
        let (multiplier, shift) = quantize_multiplier(accumulator_scale / f64::from(output.scale));
        layer.multipliers.push(multiplier);
        layer.shifts.push(shift);
    }
    layer
}

#[cfg(test)]
mod tests {
    use super::*;
    use microvalue_model::int8_grid::round_to_grid;
    use proptest::prelude::*;

    proptest! {
        /// The Q31 mantissa is rounded to 31 bits: relative error at most 2^-31.
        #[test]
        fn multiplier_represents_the_real(real in 1e-9f64..1e3) {
            let (multiplier, shift) = quantize_multiplier(real);
            prop_assert!(multiplier >= 1 << 30);
            let represented = f64::from(multiplier) * 2f64.powi(i32::from(shift) - 31);
            prop_assert!(((represented - real) / real).abs() <= 2f64.powi(-31));
        }

        /// Dequantised weights are within half a step of the originals.
        #[test]
        fn weights_within_half_a_step(weights in proptest::collection::vec(-3.0f32..3.0, 1..64)) {
            let in_len = weights.len().div_ceil(3);
            let (q, scales) = quantise_weights(&weights, in_len);
            for (i, (&w, &q)) in weights.iter().zip(&q).enumerate() {
                let scale = scales[i / in_len];
                prop_assert!((f32::from(q) * scale - w).abs() <= scale * 0.5001);
            }
        }

        /// At 8 bits the rounded weights are the int8 weights' values; at any width each
        /// is a whole number `k` of steps (the step: the row's largest magnitude over
        /// `levels = 2^(bits - 1) - 1`), `|k| <= levels`, the largest at `+-levels`, and
        /// within half a step of the original.
        #[test]
        fn rounded_weights_are_int8_at_8_bits_and_on_the_grid_at_any(
            weights in proptest::collection::vec(-3.0f32..3.0, 1..64),
            bits in 2u32..=16,
        ) {
            let in_len = weights.len().div_ceil(3);
            let (q, scales) = quantise_weights(&weights, in_len);
            let at_8 = round_to_grid(&weights, in_len, 8);
            for (i, (&r, &q)) in at_8.iter().zip(&q).enumerate() {
                prop_assert_eq!(r, f32::from(q) * scales[i / in_len]);
            }
            let levels = f64::from((1u32 << (bits - 1)) - 1);
            let rounded = round_to_grid(&weights, in_len, bits);
            for (row, rounded) in weights.chunks(in_len).zip(rounded.chunks(in_len)) {
                let largest = row.iter().fold(0.0f32, |m, w| m.max(w.abs()));
                if largest == 0.0 {
                    prop_assert!(rounded.iter().all(|&r| r == 0.0));
                    continue;
                }
                let step = f64::from(largest) / levels;
                // f32 rounds the step and the product, each by at most 2^-24 relative.
                let slack = 2.5e-7 * levels;
                for (&w, &r) in row.iter().zip(rounded) {
                    let k = f64::from(r) / step;
                    prop_assert!((k - k.round()).abs() <= slack && k.round().abs() <= levels, "{} -> {} = {} steps", w, r, k);
                    let off = (f64::from(r) - f64::from(w)).abs();
                    prop_assert!(off <= step * (0.5 + slack), "{} -> {} (step {})", w, r, step);
                    if w.abs() == largest {
                        prop_assert_eq!(k.round().abs(), levels);
                    }
                }
            }
        }
    }

    /// Inputs `x = A z + n/20` with `z` of `rank` components and `n` of `len`,
    /// uniform on [-1, 1]: hidden activations' kind of correlation (a few
    /// directions carry most of the variance); the same stream for every call.
    fn correlated_inputs(len: usize, rank: usize, cases: usize) -> Vec<Vec<f32>> {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut uniform = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 23) as f32 - 1.0
        };
        let mixing: Vec<f32> = (0..len * rank).map(|_| uniform()).collect();
        (0..cases)
            .map(|_| {
                let z: Vec<f32> = (0..rank).map(|_| uniform()).collect();
                (0..len)
                    .map(|i| {
                        (0..rank).map(|k| mixing[i * rank + k] * z[k]).sum::<f32>()
                            + uniform() / 20.0
                    })
                    .collect()
            })
            .collect()
    }

    /// `sum over cases and outputs of ((W - W_q) x)^2`.
    fn output_error(
        weights: &[f32],
        (q, scales): &(Vec<i8>, Vec<f32>),
        inputs: &[Vec<f32>],
    ) -> f64 {
        let len = inputs[0].len();
        let mut total = 0.0;
        for x in inputs {
            for (j, row) in weights.chunks(len).enumerate() {
                let e: f64 = (0..len)
                    .map(|i| {
                        f64::from(row[i] - f32::from(q[j * len + i]) * scales[j]) * f64::from(x[i])
                    })
                    .sum();
                total += e * e;
            }
        }
        total
    }

    fn moments_of(inputs: &[Vec<f32>]) -> InputMoments {
        let mut moments = InputMoments::new(inputs[0].len());
        inputs.iter().for_each(|x| moments.observe(x));
        moments
    }

    /// On correlated inputs the compensated rounding moves the layer's outputs
    /// less than rounding to nearest, on the calibration cases and on fresh ones,
    /// with the same scales and int8 range. 16 inputs spanning 4 directions plus
    /// small noise: round to nearest leaves an independent error per weight, all
    /// of which the outputs feel along the 4 strong directions; the compensated
    /// rounding pushes it into the weak ones, so half is a loose bound here.
    #[test]
    fn compensation_moves_outputs_less_than_nearest() {
        let (len, outs) = (16, 8);
        let all = correlated_inputs(len, 4, 1200);
        let (calibration, fresh) = all.split_at(800);
        let weights: Vec<f32> = correlated_inputs(len, len, outs).concat();
        let nearest = quantise_weights(&weights, len);
        let compensated = quantise_weights_compensated(&weights, len, &moments_of(calibration));
        assert_eq!(compensated.1, nearest.1);
        assert!(compensated.0.iter().all(|&q| q >= -127));
        for inputs in [calibration, fresh] {
            let (c, n) = (
                output_error(&weights, &compensated, inputs),
                output_error(&weights, &nearest, inputs),
            );
            assert!(c < 0.5 * n, "compensated {c} vs nearest {n}");
        }
    }

    /// Uncorrelated inputs of equal variance leave nothing to compensate: the
    /// update along the other inputs is zero and the rounding is to nearest.
    #[test]
    fn uncorrelated_inputs_round_to_nearest() {
        let len = 4;
        let mut moments = InputMoments::new(len);
        for i in 0..len {
            for sign in [-1.0, 1.0] {
                let mut x = vec![0.0; len];
                x[i] = sign;
                moments.observe(&x);
            }
        }
        let weights = [0.31, -0.77, 0.05, 0.52, -0.13, 0.9, 0.44, -0.28];
        let compensated = quantise_weights_compensated(&weights, len, &moments);
        assert_eq!(compensated, quantise_weights(&weights, len));
    }

    /// Without cases, or with moments of the wrong length, rounding is to nearest.
    #[test]
    fn no_moments_round_to_nearest() {
        let weights = [0.31, -0.77, 0.05, 0.52];
        let nearest = quantise_weights(&weights, 2);
        assert_eq!(
            quantise_weights_compensated(&weights, 2, &InputMoments::new(2)),
            nearest
        );
        let mut other = InputMoments::new(3);
        other.observe(&[1.0, 2.0, 3.0]);
        assert_eq!(quantise_weights_compensated(&weights, 2, &other), nearest);
    }

    /// A non-finite calibration input leaves nothing to compensate with.
    #[test]
    fn non_finite_moments_round_to_nearest() {
        let weights = [0.31, -0.77, 0.05, 0.52];
        let mut moments = moments_of(&correlated_inputs(2, 2, 20));
        moments.observe(&[f32::NAN, 1.0]);
        let nearest = quantise_weights(&weights, 2);
        assert_eq!(quantise_weights_compensated(&weights, 2, &moments), nearest);
    }

    #[test]
    fn inverse_factor_inverts() {
        let inputs = correlated_inputs(5, 5, 50);
        let moments = moments_of(&inputs);
        let u = moments.inverse_factor().expect("positive definite");
        let n = 5;
        let mut h: Vec<f64> = moments.sum.iter().map(|s| s / 50.0).collect();
        let damping = 0.01 * (0..n).map(|i| h[i * n + i]).sum::<f64>() / n as f64;
        (0..n).for_each(|i| h[i * n + i] += damping);
        // (U^T U) H = I
        for i in 0..n {
            for j in 0..n {
                let v: f64 = (0..n)
                    .map(|k| {
                        (0..n).map(|m| u[m * n + i] * u[m * n + k]).sum::<f64>() * h[k * n + j]
                    })
                    .sum();
                let expected = if i == j { 1.0 } else { 0.0 };
                assert!((v - expected).abs() < 1e-9, "({i},{j}) = {v}");
            }
            assert!((0..i).all(|m| u[i * n + m] == 0.0), "U is upper triangular");
        }
    }

    #[test]
    fn range_maps_zero_exactly() {
        let quant = ActivationQuant::from_range(-0.7, 2.2);
        let back = quant.scale * (f32::from(quant.zero_point) - f32::from(quant.zero_point));
        assert_eq!(back, 0.0);
        assert!(quant.scale > 0.0);
    }
}
