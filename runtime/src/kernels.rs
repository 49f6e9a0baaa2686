//! The kernels: plain loops over little-endian byte slices (the blob's weights
//! and the scratch arena), in a fixed summation order so that every target
//! computes the same bits. Lengths are checked at load; a kernel given
//! mismatched slices processes the shorter length and never panics.

use crate::fixed_point::multiply_by_quantized_multiplier;
use crate::format::Activation;

#[cfg(microvalue_arm_dsp)]
mod arm_dsp;
mod sin_cos;
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
mod x86_sse2;

/// `sqrt(x)`, correctly rounded: the FPU's instruction where the core has
/// one, libm's `sqrtf` elsewhere (the same bits).
pub(crate) fn sqrtf(x: f32) -> f32 {
    #[cfg(all(microvalue_arm_dsp, target_abi = "eabihf"))]
    return arm_dsp::sqrtf(x);
    #[cfg(not(all(microvalue_arm_dsp, target_abi = "eabihf")))]
    return libm::sqrtf(x);
}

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

/// `acc + sum_i a_i b_i` of f32 bytes, one term after another in index order.
#[inline(always)]
fn add_products_f32(acc: f32, a: &[u8], b: &[u8]) -> f32 {
    f32s(a).zip(f32s(b)).fold(acc, |acc, (a, b)| acc + a * b)
}

/// Dot product of f32 bytes, starting from `start`, in index order. Blocks
/// of four keep the loop overhead off most terms without changing the order.
fn dot_f32(start: f32, a: &[u8], b: &[u8]) -> f32 {
    let (blocks_a, blocks_b) = (a.chunks_exact(16), b.chunks_exact(16));
    let tails = (blocks_a.remainder(), blocks_b.remainder());
    let mut acc = start;
    for (a, b) in blocks_a.zip(blocks_b) {
        acc = add_products_f32(acc, a, b);
    }
    add_products_f32(acc, tails.0, tails.1)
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

/// The four rows of a block of `4 row_len` matrix bytes.
fn four_rows(block: &[u8], row_len: usize) -> Option<[&[u8]; 4]> {
    let mut rows = block.chunks_exact(row_len);
    Some([rows.next()?, rows.next()?, rows.next()?, rows.next()?])
}

/// How one dense mode reads and accumulates: `x` elements of `X_BYTES`
/// bytes, weights of `W_BYTES` bytes, into an accumulator.
trait Dot {
    const X_BYTES: usize;
    const W_BYTES: usize;
    type Acc: Copy;
    type X: Copy;
    fn x(&self, bytes: &[u8]) -> Self::X;
    fn mac(acc: Self::Acc, w: &[u8], x: Self::X) -> Self::Acc;
}

/// Four dot products with the same `x`: each `x_i` is read once for four
/// rows, and the loop runs over blocks of four elements. Every row's terms
/// are added in index order, so the sums equal four plain loops bit for bit.
#[inline(always)]
fn dot4<D: Dot>(dot: &D, start: [D::Acc; 4], rows: [&[u8]; 4], x: &[u8]) -> [D::Acc; 4] {
    let [r0, r1, r2, r3] = rows.map(|row| row.chunks_exact(4 * D::W_BYTES));
    let mut x_blocks = x.chunks_exact(4 * D::X_BYTES);
    let tails = [
        r0.remainder(),
        r1.remainder(),
        r2.remainder(),
        r3.remainder(),
    ];
    let mut acc = start;
    let blocks = x_blocks.by_ref().zip(r0).zip(r1).zip(r2).zip(r3);
    for ((((x, a), b), c), d) in blocks {
        acc = dot4_block(dot, acc, [a, b, c, d], x);
    }
    dot4_block(dot, acc, tails, x_blocks.remainder())
}

/// [`dot4`] over one block (or the tail) of up to four elements.
#[inline(always)]
fn dot4_block<D: Dot>(dot: &D, start: [D::Acc; 4], rows: [&[u8]; 4], x: &[u8]) -> [D::Acc; 4] {
    let [r0, r1, r2, r3] = rows.map(|row| row.chunks_exact(D::W_BYTES));
    let terms = x.chunks_exact(D::X_BYTES).zip(r0).zip(r1).zip(r2).zip(r3);
    let mut acc = start;
    for ((((x, a), b), c), d) in terms {
        let x = dot.x(x);
        acc = [
            D::mac(acc[0], a, x),
            D::mac(acc[1], b, x),
            D::mac(acc[2], c, x),
            D::mac(acc[3], d, x),
        ];
    }
    acc
}

/// The first word of a slice (zero if shorter).
fn word(bytes: &[u8]) -> [u8; 4] {
    words(bytes).next().unwrap_or_default()
}

/// f32 weights, f32 inputs.
#[cfg(not(all(microvalue_arm_dsp, target_abi = "eabihf")))]
struct F32Dot;

#[cfg(not(all(microvalue_arm_dsp, target_abi = "eabihf")))]
impl Dot for F32Dot {
    const X_BYTES: usize = 4;
    const W_BYTES: usize = 4;
    type Acc = f32;
    type X = f32;
    fn x(&self, bytes: &[u8]) -> f32 {
        f32::from_le_bytes(word(bytes))
    }
    fn mac(acc: f32, w: &[u8], x: f32) -> f32 {
        acc + f32::from_le_bytes(word(w)) * x
    }
}

/// int8 weights, f32 inputs.
struct W8Dot;

impl Dot for W8Dot {
    const X_BYTES: usize = 4;
    const W_BYTES: usize = 1;
    type Acc = f32;
    type X = f32;
    fn x(&self, bytes: &[u8]) -> f32 {
        f32::from_le_bytes(word(bytes))
    }
    fn mac(acc: f32, w: &[u8], x: f32) -> f32 {
        acc + f32::from(w.first().copied().unwrap_or(0) as i8) * x
    }
}

/// The four f32 values of a 16-byte block.
#[cfg(not(all(microvalue_arm_dsp, target_abi = "eabihf")))]
fn four_f32s(block: &[u8]) -> [f32; 4] {
    let mut values = [0.0f32; 4];
    for (value, x) in values.iter_mut().zip(f32s(block)) {
        *value = x;
    }
    values
}

/// The four i32 values of a 16-byte block.
#[cfg(not(microvalue_arm_dsp))]
fn four_i32s(block: &[u8]) -> [i32; 4] {
    let mut values = [0i32; 4];
    for (value, x) in values.iter_mut().zip(i32s(block)) {
        *value = x;
    }
    values
}

/// How many outputs a dense layer computes four at a time: whole blocks of
/// four rows that have their four outputs and per-output parameters.
/// `bytes_per_output` lists (slice length, bytes per output) pairs.
fn outputs_in_blocks(rows: usize, bytes_per_output: &[(usize, usize)]) -> usize {
    let outputs = bytes_per_output
        .iter()
        .map(|&(len, per)| len / per)
        .fold(rows, usize::min);
    outputs - outputs % 4
}

/// The part of `bytes` from output `first` on, `per` bytes per output.
fn from_output(bytes: &[u8], first: usize, per: usize) -> &[u8] {
    bytes.get(first * per..).unwrap_or_default()
}

/// The outputs of `y`'s whole blocks of four rows, `y_j = b_j + sum_i w_ji x_i`.
#[cfg(not(all(microvalue_arm_dsp, target_abi = "eabihf")))]
fn blocks_f32(x: &[u8], y: &mut [u8], weights: &[u8], bias: &[u8]) {
    let row_len = x.len();
    let blocks = weights.chunks_exact(4 * row_len).zip(bias.chunks_exact(16));
    for (out, (block, b)) in y.chunks_exact_mut(16).zip(blocks) {
        if let Some(rows) = four_rows(block, row_len) {
            let sums = dot4(&F32Dot, four_f32s(b), rows, x);
            write_f32s(out, sums.into_iter());
        }
    }
}

/// The outputs of `y`'s whole blocks of four rows, eight rows at a time and
/// a last block of four: the whole groups of four columns in assembly, then
/// the tail columns as the portable loop takes them.
#[cfg(all(microvalue_arm_dsp, target_abi = "eabihf"))]
fn blocks_f32(x: &[u8], y: &mut [u8], weights: &[u8], bias: &[u8]) {
    let row_len = x.len();
    let body = row_len - row_len % 16;
    let x_tail = x.get(body..).unwrap_or_default();
    let add_tails = |out: &mut [u8], rows: &[u8]| {
        if x_tail.is_empty() {
            return;
        }
        for (slot, row) in words_mut(out).zip(rows.chunks_exact(row_len)) {
            let row_tail = row.get(body..).unwrap_or_default();
            *slot = add_products_f32(f32::from_le_bytes(*slot), row_tail, x_tail).to_le_bytes();
        }
    };
    let mut outs = y.chunks_exact_mut(32);
    let mut blocks = weights.chunks_exact(8 * row_len);
    let mut biases = bias.chunks_exact(32);
    let eights = outs.by_ref().zip(blocks.by_ref()).zip(biases.by_ref());
    for ((out, block), b) in eights {
        if let (Ok(out), Ok(b)) = (<&mut [u8; 32]>::try_from(out), <&[u8; 32]>::try_from(b)) {
            arm_dsp::block8_f32(x, block, b, out);
            add_tails(out, block);
        }
    }
    let out = <&mut [u8; 16]>::try_from(outs.into_remainder());
    if let (Ok(out), Ok(b)) = (out, <&[u8; 16]>::try_from(biases.remainder())) {
        arm_dsp::block4_f32(x, blocks.remainder(), b, out);
        add_tails(out, blocks.remainder());
    }
}

/// f32 dense layer: `y_j = b_j + sum_i w_ji x_i`, each sum in index order.
#[inline(never)] // its code the same whatever else the executor inlines
pub(crate) fn dense_f32(x: &[u8], y: &mut [u8], weights: &[u8], bias: &[u8]) {
    let row_len = x.len();
    if row_len == 0 {
        return;
    }
    let blocked = outputs_in_blocks(weights.len() / row_len, &[(y.len(), 4), (bias.len(), 4)]);
    let (y_blocks, y_rest) = y.split_at_mut_checked(blocked * 4).unwrap_or_default();
    let blocked_weights = weights.get(..blocked * row_len).unwrap_or_default();
    let blocked_bias = bias.get(..blocked * 4).unwrap_or_default();
    blocks_f32(x, y_blocks, blocked_weights, blocked_bias);
    let rows = from_output(weights, blocked, row_len).chunks_exact(row_len);
    let outputs = rows
        .zip(f32s(from_output(bias, blocked, 4)))
        .map(|(row, b)| dot_f32(b, row, x));
    write_f32s(y_rest, outputs);
}

/// Weight-only int8 dense layer: `y_j = scale_j * sum_i q_ji x_i + b_j`.
#[inline(never)] // its code the same whatever else the executor inlines
pub(crate) fn dense_w8(x: &[u8], y: &mut [u8], weights: &[u8], scales: &[u8], bias: &[u8]) {
    let row_len = x.len() / 4;
    if row_len == 0 {
        return;
    }
    let per_output = [(y.len(), 4), (scales.len(), 4), (bias.len(), 4)];
    let blocked = outputs_in_blocks(weights.len() / row_len, &per_output);
    let (y_blocks, y_rest) = y.split_at_mut_checked(blocked * 4).unwrap_or_default();
    let parameters = scales.chunks_exact(16).zip(bias.chunks_exact(16));
    let blocks = weights.chunks_exact(4 * row_len).zip(parameters);
    for (out, (block, (s, b))) in y_blocks.chunks_exact_mut(16).zip(blocks) {
        if let Some(rows) = four_rows(block, row_len) {
            let sums = dot4(&W8Dot, [0.0; 4], rows, x);
            let outputs = sums
                .into_iter()
                .zip(f32s(s).zip(f32s(b)))
                .map(|(sum, (scale, b))| scale * sum + b);
            write_f32s(out, outputs);
        }
    }
    let rows = from_output(weights, blocked, row_len).chunks_exact(row_len);
    let parameters = f32s(from_output(scales, blocked, 4)).zip(f32s(from_output(bias, blocked, 4)));
    let outputs = rows
        .zip(parameters)
        .map(|(row, (scale, b))| scale * dot_i8_f32(row, x) + b);
    write_f32s(y_rest, outputs);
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

impl W8A8Params {
    /// The int8 output of accumulator `acc` of a channel.
    fn requantize(&self, acc: i32, multiplier: i32, shift: u8) -> u8 {
        let scaled = multiply_by_quantized_multiplier(acc, multiplier, i32::from(shift as i8));
        let shifted = scaled.saturating_add(i32::from(self.output_zero_point));
        // `max` then `min`, not `clamp`: the same for a validated layer
        // (min <= max), and no panic path for one that is not.
        let clamped = shifted
            .max(i32::from(self.activation_min))
            .min(i32::from(self.activation_max));
        clamped as i8 as u8
    }
}

/// One block of four rows of an integer-only layer in block order (see
/// `FORMAT.md`): the whole groups of four columns from the front of `block`,
/// then the tail columns of `x_tail` from behind them.
#[inline(always)]
fn block_w8a8(
    start: [i32; 4],
    block: &[u8],
    (groups, x_tail): (&GroupInputs<'_>, &[u8]),
    zero: i32,
) -> [i32; 4] {
    let acc = groups.groups(start, block);
    if x_tail.is_empty() {
        return acc;
    }
    let tail = block.get(4 * groups.len()..).unwrap_or_default();
    tail_w8a8(acc, tail, x_tail, zero)
}

/// A layer's whole groups of four int8 inputs and their zero point, read by
/// every block of the layer.
#[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
struct GroupInputs<'a> {
    x: &'a [u8],
    zero: i32,
}

#[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
impl<'a> GroupInputs<'a> {
    /// The whole groups of `x` (its length a multiple of four) less `zero`.
    fn new(x: &'a [u8], zero: i32) -> Self {
        GroupInputs { x, zero }
    }

    /// The block's accumulators `start` plus its whole groups: 16 weight
    /// bytes of `w` (four from each row) per four inputs.
    fn groups(&self, start: [i32; 4], w: &[u8]) -> [i32; 4] {
        groups_w8a8(start, w, self.x, self.zero)
    }

    /// Inputs in the whole groups.
    fn len(&self) -> usize {
        self.x.len()
    }
}

#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
use x86_sse2::GroupInputs;

/// The whole column groups of a block: 16 weight bytes (four from each row)
/// per four inputs, as many groups as `x` has.
#[cfg(not(any(
    microvalue_arm_dsp,
    all(target_arch = "x86_64", target_feature = "sse2")
)))]
fn groups_w8a8(start: [i32; 4], w: &[u8], x: &[u8], zero: i32) -> [i32; 4] {
    let mut acc = start;
    for (w, x) in w.chunks_exact(16).zip(x.chunks_exact(4)) {
        let mut inputs = [0i32; 4];
        for (input, &x) in inputs.iter_mut().zip(x) {
            *input = i32::from(x as i8) - zero;
        }
        for (acc, row) in acc.iter_mut().zip(w.chunks_exact(4)) {
            let term = |acc: i32, (&w, x): (&u8, i32)| acc.wrapping_add(i32::from(w as i8) * x);
            *acc = row.iter().zip(inputs).fold(*acc, term);
        }
    }
    acc
}

#[cfg(microvalue_arm_dsp)]
use arm_dsp::groups_w8a8;

/// The tail columns of a block: each row's last `x.len()` weights, row after
/// row (`x` is not empty).
fn tail_w8a8(start: [i32; 4], w: &[u8], x: &[u8], zero: i32) -> [i32; 4] {
    let mut acc = start;
    for (acc, row) in acc.iter_mut().zip(w.chunks_exact(x.len().max(1))) {
        *acc = dot_i8(*acc, row, x, zero);
    }
    acc
}

/// The outputs of an integer-only layer that fill whole blocks of four
/// (`y.len() / 4` blocks, fewer if a slice is short), block after block;
/// returns how many outputs it wrote.
#[cfg(not(microvalue_arm_dsp))]
fn blocks_w8a8(x: &[u8], y: &mut [u8], layer: W8A8Weights<'_>, params: W8A8Params) -> usize {
    let row_len = x.len();
    let zero_in = i32::from(params.input_zero_point);
    let channels = layer.bias.chunks_exact(16).zip(
        layer
            .multipliers
            .chunks_exact(16)
            .zip(layer.shifts.chunks_exact(4)),
    );
    let (x_body, x_tail) = x
        .split_at_checked(row_len - row_len % 4)
        .unwrap_or_default();
    let groups = GroupInputs::new(x_body, zero_in);
    let blocks = layer.weights.chunks_exact(4 * row_len.max(1)).zip(channels);
    let mut written = 0;
    for (out, (block, (bias, (multipliers, shifts)))) in y.chunks_exact_mut(4).zip(blocks) {
        let sums = block_w8a8(four_i32s(bias), block, (&groups, x_tail), zero_in);
        let channels = i32s(multipliers).zip(shifts);
        for ((out, acc), (multiplier, &shift)) in out.iter_mut().zip(sums).zip(channels) {
            *out = params.requantize(acc, multiplier, shift);
        }
        written += 4;
    }
    written
}

#[cfg(microvalue_arm_dsp)]
use arm_dsp::blocks_w8a8;

/// Integer-only dense layer, TFLite-Micro's per-channel fully connected
/// kernel, over weights in block order.
#[inline(never)] // its code the same whatever else the executor inlines
pub(crate) fn dense_w8a8(x: &[u8], y: &mut [u8], layer: W8A8Weights<'_>, params: W8A8Params) {
    let row_len = x.len();
    if row_len == 0 {
        return;
    }
    let blocked = blocks_w8a8(x, y, layer, params);
    // Most layers end in a whole block; setting up the rest would cost more.
    if let Some(y_rest) = y.get_mut(blocked..).filter(|rest| !rest.is_empty()) {
        rows_w8a8(x, y_rest, layer, params, blocked);
    }
}

/// `y_rest`, the outputs of an integer-only layer from output `blocked` on,
/// one row at a time.
#[inline(never)] // keeps the common case, a layer of whole blocks, short
fn rows_w8a8(
    x: &[u8],
    y_rest: &mut [u8],
    layer: W8A8Weights<'_>,
    params: W8A8Params,
    blocked: usize,
) {
    let row_len = x.len();
    let zero_in = i32::from(params.input_zero_point);
    let channels = i32s(from_output(layer.bias, blocked, 4)).zip(
        i32s(from_output(layer.multipliers, blocked, 4))
            .zip(from_output(layer.shifts, blocked, 1).iter()),
    );
    let rows = from_output(layer.weights, blocked, row_len).chunks_exact(row_len);
    for (out, (row, (bias, (multiplier, &shift)))) in y_rest.iter_mut().zip(rows.zip(channels)) {
        let acc = dot_i8(bias, row, x, zero_in);
        *out = params.requantize(acc, multiplier, shift);
    }
}

/// Integer multiply-accumulate with an f32 output: `y_j = scale_j * acc_j + b_j`,
/// `acc_j = sum_i q_ji (x_i - zero)` over int8 input bytes and weights in
/// block order, as [`dense_w8a8`] accumulates.
#[inline(never)] // its code the same whatever else the executor inlines
pub(crate) fn dense_w8a8_to_f32(
    x: &[u8],
    y: &mut [u8],
    weights: &[u8],
    (scales, bias): (&[u8], &[u8]),
    zero_point: i8,
) {
    let row_len = x.len();
    if row_len == 0 {
        return;
    }
    let zero = i32::from(zero_point);
    let per_output = [(y.len(), 4), (scales.len(), 4), (bias.len(), 4)];
    let blocked = outputs_in_blocks(weights.len() / row_len, &per_output);
    let (y_blocks, y_rest) = y.split_at_mut_checked(blocked * 4).unwrap_or_default();
    let (x_body, x_tail) = x
        .split_at_checked(row_len - row_len % 4)
        .unwrap_or_default();
    let groups = GroupInputs::new(x_body, zero);
    let parameters = scales.chunks_exact(16).zip(bias.chunks_exact(16));
    let blocks = weights.chunks_exact(4 * row_len).zip(parameters);
    for (out, (block, (s, b))) in y_blocks.chunks_exact_mut(16).zip(blocks) {
        let sums = block_w8a8([0; 4], block, (&groups, x_tail), zero);
        let outputs = sums
            .into_iter()
            .zip(f32s(s).zip(f32s(b)))
            .map(|(acc, (scale, b))| scale * acc as f32 + b);
        write_f32s(out, outputs);
    }
    let rows = from_output(weights, blocked, row_len).chunks_exact(row_len);
    let parameters = f32s(from_output(scales, blocked, 4)).zip(f32s(from_output(bias, blocked, 4)));
    let outputs = rows
        .zip(parameters)
        .map(|(row, (scale, b))| scale * dot_i8(0, row, x, zero) as f32 + b);
    write_f32s(y_rest, outputs);
}

/// `tanh x` from one exponential, as `1 - 2 / (e^2|x| + 1)` with the sign of
/// `x` (1 once the exponential overflows; NaN stays NaN), and below
/// |x| = 1/4, where that difference would cancel, as its Taylor series to
/// `x^9` (the next term is under 2^-26 of `x` there). libm's `tanhf` needs
/// `expm1f` besides `expf`, half a kilobyte of flash more.
fn tanh(x: f32) -> f32 {
    let a = x.abs();
    let t = if a < 0.25 {
        let z = a * a;
        a + a * z * (-1.0 / 3.0 + z * (2.0 / 15.0 + z * (-17.0 / 315.0 + z * (62.0 / 2835.0))))
    } else {
        1.0 - 2.0 / (libm::expf(2.0 * a) + 1.0)
    };
    t.copysign(x)
}

/// `x tanh(softplus(x))` with one exponential: with `n = e^x (e^x + 2)`,
/// `tanh(ln(1 + e^x)) = n / (n + 2)` exactly; taken as `x` above 20, where
/// `tanh(softplus(x))` is 1 in f32 (and `n` would overflow above 44).
fn mish(x: f32) -> f32 {
    if x > 20.0 {
        x
    } else {
        let e = libm::expf(x);
        let n = e * (e + 2.0);
        x * n / (n + 2.0)
    }
}

impl Activation {
    /// The function at `x`, in the runtime's f32 arithmetic (the exporter
    /// builds int8 tables with it, so a table holds what the f32 op computes).
    pub fn apply(self, x: f32) -> f32 {
        match self {
            Activation::Relu => {
                if x > 0.0 {
                    x
                } else {
                    0.0
                }
            }
            Activation::Silu => x / (1.0 + libm::expf(-x)),
            Activation::Mish => mish(x),
            Activation::Tanh => tanh(x),
        }
    }
}

/// An elementwise function in place.
pub(crate) fn activation_in_place(function: Activation, bytes: &mut [u8]) {
    map_f32s_in_place(bytes, |x| function.apply(x));
}

/// int8 to int8 through a table: entry `q + 128` is the output for input `q`.
pub(crate) fn lookup(x: &[u8], y: &mut [u8], table: &[u8]) {
    for (out, &q) in y.iter_mut().zip(x) {
        // `q as i8 + 128` is the byte with its top bit flipped.
        *out = table.get(usize::from(q ^ 0x80)).copied().unwrap_or(0);
    }
}

/// Layer normalisation in place, biased variance, two passes.
pub(crate) fn layer_norm(bytes: &mut [u8], gain: &[u8], bias: &[u8], epsilon: f32) {
    let len = (bytes.len() / 4) as f32;
    if len == 0.0 {
        return;
    }
    let mean = f32s(bytes).fold(0.0f32, |acc, x| acc + x) / len;
    let variance = f32s(bytes).fold(0.0f32, |acc, x| acc + (x - mean) * (x - mean)) / len;
    let inverse_std = 1.0 / sqrtf(variance + epsilon);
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
    for (i, (sine, cosine)) in words_mut(sines).zip(words_mut(cosines)).enumerate() {
        let (s, c) = sin_cos::sin_cos(t * frequency(i));
        *sine = s.to_le_bytes();
        *cosine = c.to_le_bytes();
    }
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
