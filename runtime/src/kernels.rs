//! The kernels: plain loops over little-endian byte slices (the blob's weights
//! and the scratch arena), in a fixed summation order so that every target
//! computes the same bits. Lengths are checked at load; a kernel given
//! mismatched slices processes the shorter length and never panics.

use crate::fixed_point::multiply_by_quantized_multiplier;
use crate::format::Activation;

/// The 4-byte words of a byte slice (a short tail is ignored). A mapped
/// `chunks_exact` keeps random access, so zipped loops compile tight.
fn words(bytes: &[u8]) -> impl Iterator<Item = [u8; 4]> + '_ {
    bytes
        .chunks_exact(4)
        .map(|word| <[u8; 4]>::try_from(word).unwrap_or_default())
}

/// The 4-byte words of a byte slice, writable.
fn words_mut(bytes: &mut [u8]) -> impl Iterator<Item = &mut [u8; 4]> + '_ {
    bytes.chunks_exact_mut(4).flat_map(<&mut [u8; 4]>::try_from)
}

/// Reads the f32 values of a little-endian byte slice.
pub(crate) fn f32s(bytes: &[u8]) -> impl Iterator<Item = f32> + '_ {
    words(bytes).map(f32::from_le_bytes)
}

/// Reads the i32 values of a little-endian byte slice.
pub(crate) fn i32s(bytes: &[u8]) -> impl Iterator<Item = i32> + '_ {
    words(bytes).map(i32::from_le_bytes)
}

/// Writes `values` into a byte slice, 4 bytes each.
pub(crate) fn write_f32s(bytes: &mut [u8], values: impl Iterator<Item = f32>) {
    for (slot, value) in words_mut(bytes).zip(values) {
        *slot = value.to_le_bytes();
    }
}

/// Applies `f` to every f32 of a byte slice in place.
fn map_f32s_in_place(bytes: &mut [u8], f: impl Fn(f32) -> f32) {
    for slot in words_mut(bytes) {
        *slot = f(f32::from_le_bytes(*slot)).to_le_bytes();
    }
}

/// Dot product of f32 bytes, starting from `start`, in index order. Blocks
/// of four keep the loop overhead off most terms without changing the order.
fn dot_f32(start: f32, a: &[u8], b: &[u8]) -> f32 {
    let (blocks_a, blocks_b) = (a.chunks_exact(16), b.chunks_exact(16));
    let tails = (blocks_a.remainder(), blocks_b.remainder());
    let mut acc = start;
    for (a, b) in blocks_a.zip(blocks_b) {
        acc = f32s(a).zip(f32s(b)).fold(acc, |acc, (a, b)| acc + a * b);
    }
    f32s(tails.0)
        .zip(f32s(tails.1))
        .fold(acc, |acc, (a, b)| acc + a * b)
}

/// `sum_i q_i x_i` of int8 and f32 bytes in index order, in blocks of four.
fn dot_i8_f32(q: &[u8], x: &[u8]) -> f32 {
    let (blocks_q, blocks_x) = (q.chunks_exact(4), x.chunks_exact(16));
    let tails = (blocks_q.remainder(), blocks_x.remainder());
    let term = |acc: f32, (&q, x): (&u8, f32)| acc + f32::from(q as i8) * x;
    let mut acc = 0.0f32;
    for (q, x) in blocks_q.zip(blocks_x) {
        acc = q.iter().zip(f32s(x)).fold(acc, term);
    }
    tails.0.iter().zip(f32s(tails.1)).fold(acc, term)
}

/// `bias + sum_i w_i (x_i - zero)` of int8 bytes, in blocks of four; the
/// wrapping adds are exact under the load-time accumulator bound.
fn dot_i8(bias: i32, w: &[u8], x: &[u8], zero: i32) -> i32 {
    let (blocks_w, blocks_x) = (w.chunks_exact(4), x.chunks_exact(4));
    let tails = (blocks_w.remainder(), blocks_x.remainder());
    let term = |acc: i32, (&w, &x): (&u8, &u8)| {
        acc.wrapping_add(i32::from(w as i8) * (i32::from(x as i8) - zero))
    };
    let mut acc = bias;
    for (w, x) in blocks_w.zip(blocks_x) {
        acc = w.iter().zip(x).fold(acc, term);
    }
    tails.0.iter().zip(tails.1).fold(acc, term)
}

/// f32 dense layer: `y_j = b_j + sum_i w_ji x_i`.
pub(crate) fn dense_f32(x: &[u8], y: &mut [u8], weights: &[u8], bias: &[u8]) {
    if x.is_empty() {
        return;
    }
    let rows = weights.chunks_exact(x.len());
    let outputs = rows.zip(f32s(bias)).map(|(row, b)| dot_f32(b, row, x));
    write_f32s(y, outputs);
}

/// Weight-only int8 dense layer: `y_j = scale_j * sum_i q_ji x_i + b_j`.
pub(crate) fn dense_w8(x: &[u8], y: &mut [u8], weights: &[u8], scales: &[u8], bias: &[u8]) {
    let in_len = x.len() / 4;
    if in_len == 0 {
        return;
    }
    let outputs = weights
        .chunks_exact(in_len)
        .zip(f32s(scales).zip(f32s(bias)))
        .map(|(row, (scale, b))| scale * dot_i8_f32(row, x) + b);
    write_f32s(y, outputs);
}

/// The parameters of an integer-only dense layer besides its byte slices.
#[derive(Debug, Clone, Copy)]
pub(crate) struct W8A8Params {
    pub input_zero_point: i8,
    pub output_zero_point: i8,
    pub activation_min: i8,
    pub activation_max: i8,
}

/// Per-output-channel slices of an integer-only dense layer.
#[derive(Debug, Clone, Copy)]
pub(crate) struct W8A8Weights<'a> {
    pub weights: &'a [u8],
    pub bias: &'a [u8],
    pub multipliers: &'a [u8],
    pub shifts: &'a [u8],
}

/// Integer-only dense layer, TFLite-Micro's per-channel fully connected kernel.
pub(crate) fn dense_w8a8(x: &[u8], y: &mut [u8], layer: W8A8Weights<'_>, params: W8A8Params) {
    if x.is_empty() {
        return;
    }
    let zero_in = i32::from(params.input_zero_point);
    let channels = layer
        .weights
        .chunks_exact(x.len())
        .zip(i32s(layer.bias))
        .zip(i32s(layer.multipliers).zip(layer.shifts.iter()));
    for (out, ((row, bias), (multiplier, &shift))) in y.iter_mut().zip(channels) {
        let acc = dot_i8(bias, row, x, zero_in);
        let scaled = multiply_by_quantized_multiplier(acc, multiplier, i32::from(shift as i8));
        let shifted = scaled.saturating_add(i32::from(params.output_zero_point));
        let clamped = shifted.clamp(
            i32::from(params.activation_min),
            i32::from(params.activation_max),
        );
        *out = clamped as i8 as u8;
    }
}

/// `softplus(x) = ln(1 + e^x)`, taken as `x` above 20 where they agree in f32.
fn softplus(x: f32) -> f32 {
    if x > 20.0 {
        x
    } else {
        libm::log1pf(libm::expf(x))
    }
}

/// The elementwise function itself.
pub(crate) fn activation(function: Activation, x: f32) -> f32 {
    match function {
        Activation::Relu => {
            if x > 0.0 {
                x
            } else {
                0.0
            }
        }
        Activation::Silu => x / (1.0 + libm::expf(-x)),
        Activation::Mish => x * libm::tanhf(softplus(x)),
        Activation::Tanh => libm::tanhf(x),
    }
}

/// An elementwise function in place.
pub(crate) fn activation_in_place(function: Activation, bytes: &mut [u8]) {
    map_f32s_in_place(bytes, |x| activation(function, x));
}

/// Layer normalisation in place, biased variance, two passes.
pub(crate) fn layer_norm(bytes: &mut [u8], gain: &[u8], bias: &[u8], epsilon: f32) {
    let len = (bytes.len() / 4) as f32;
    if len == 0.0 {
        return;
    }
    let mean = f32s(bytes).fold(0.0f32, |acc, x| acc + x) / len;
    let variance = f32s(bytes).fold(0.0f32, |acc, x| acc + (x - mean) * (x - mean)) / len;
    let inverse_std = 1.0 / libm::sqrtf(variance + epsilon);
    let scales = f32s(gain).zip(f32s(bias));
    for (slot, (g, b)) in words_mut(bytes).zip(scales) {
        let x = f32::from_le_bytes(*slot);
        *slot = ((x - mean) * inverse_std * g + b).to_le_bytes();
    }
}

/// `y += x`, elementwise.
pub(crate) fn add_in_place(x: &[u8], y: &mut [u8]) {
    for (slot, x) in words_mut(y).zip(f32s(x)) {
        *slot = (f32::from_le_bytes(*slot) + x).to_le_bytes();
    }
}

/// Sinusoidal embedding of the timestep `t`: sines then cosines.
pub(crate) fn timestep_embedding(t: f32, y: &mut [u8], max_period: f32) {
    let half = y.len() / 8;
    if half == 0 {
        return;
    }
    let log_period = libm::logf(max_period);
    let frequency = |i: usize| libm::expf(-log_period * i as f32 / half as f32);
    let Some((sines, cosines)) = y.split_at_mut_checked(half * 4) else {
        return;
    };
    write_f32s(sines, (0..half).map(|i| libm::sinf(t * frequency(i))));
    write_f32s(cosines, (0..half).map(|i| libm::cosf(t * frequency(i))));
}

/// f32 to int8: `clamp(round(x / scale) + zero_point, -128, 127)`.
pub(crate) fn quantize(x: &[u8], y: &mut [u8], scale: f32, zero_point: i8) {
    for (out, x) in y.iter_mut().zip(f32s(x)) {
        // `as` saturates (and maps NaN to 0); inputs are finite by then anyway.
        let q = (libm::roundf(x / scale) as i32).saturating_add(i32::from(zero_point));
        *out = q.clamp(-128, 127) as i8 as u8;
    }
}

/// int8 to f32: `scale * (q - zero_point)`.
pub(crate) fn dequantize(x: &[u8], y: &mut [u8], scale: f32, zero_point: i8) {
    let values = x
        .iter()
        .map(|&q| scale * (i32::from(q as i8) - i32::from(zero_point)) as f32);
    write_f32s(y, values);
}
