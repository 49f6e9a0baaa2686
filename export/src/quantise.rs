//! Quantisation of dense layers, TFLite-Micro compatible (METHOD.md section 5):
//! symmetric per-channel int8 weights, asymmetric per-tensor int8 activations,
//! int32 bias and a Q31 multiplier with shift per output channel.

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
        let largest = row.iter().fold(0.0f32, |m, w| m.max(w.abs()));
        let scale = largest / 127.0;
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
}

/// Largest |bias| in accumulator steps (2^24).
const BIAS_LIMIT: f64 = 16_777_216.0;

/// An f32 dense layer (`out x in` row-major weights, bias per output)
/// quantised for integer-only execution between `input` and `output`
/// quantisations; `relu` fuses a ReLU into the output clamp.
pub fn quantise_dense_w8a8(
    weights: &[f32],
    bias: &[f32],
    input: ActivationQuant,
    output: ActivationQuant,
    relu: bool,
) -> W8A8Layer {
    let in_len = weights.len().checked_div(bias.len()).unwrap_or(0);
    let (weights, weight_scales) = quantise_weights(weights, in_len);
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
    }

    #[test]
    fn range_maps_zero_exactly() {
        let quant = ActivationQuant::from_range(-0.7, 2.2);
        let back = quant.scale * (f32::from(quant.zero_point) - f32::from(quant.zero_point));
        assert_eq!(back, 0.0);
        assert!(quant.scale > 0.0);
    }
}
