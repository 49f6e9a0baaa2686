//! The int8 weight grid of the exporter (`docs/quantisation.md`): a dense layer's row `j` on the
//! grid `k s_j`, `s_j = max_i |W_ji| / 127`, `k` in `-127..=127` (symmetric, per output
//! channel), and the same grid at other widths.

/// Steps on each side of 0 of a `bits`-bit symmetric grid (`bits` clamped to `2..=24`).
pub fn grid_levels(bits: u32) -> f32 {
    ((1u64 << (bits.clamp(2, 24) - 1)) - 1) as f32
}

/// The grid step of one output channel's weights with `levels` steps on each side of 0: its
/// largest magnitude is the last.
pub fn channel_step(row: &[f32], levels: f32) -> f32 {
    row.iter().fold(0.0f32, |m, w| m.max(w.abs())) / levels
}

/// Finite row-major `[outputs][inputs]` weights rounded to nearest on the per-channel symmetric
/// grid of a `bits`-bit integer ([`grid_levels`] steps on each side of 0, the row's largest
/// magnitude the last; `bits` in `2..=24`), back in f32. For 8 bits these are exactly the
/// values the exporter's int8 weights stand for; the export report's precision sweep builds
/// f32 blobs from other widths to see how many bits a model's decisions need. A row of zeros
/// stays zero.
pub fn round_to_grid(weights: &[f32], inputs: usize, bits: u32) -> Vec<f32> {
    let levels = grid_levels(bits);
    weights
        .chunks(inputs.max(1))
        .flat_map(|row| {
            let scale = channel_step(row, levels);
            row.iter().map(move |&w| {
                if scale == 0.0 {
                    0.0
                } else {
                    (w / scale).round().clamp(-levels, levels) * scale
                }
            })
        })
        .collect()
}
