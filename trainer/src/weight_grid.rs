//! Training on the int8 weight grid (quantisation-aware training).
//!
//! The exporter stores a dense layer's weights as symmetric per-output-channel int8 (the grid
//! of `microvalue_model::int8_grid`). A network trained with `--int8-steps N` computes every forward pass of its last `N`
//! optimisation steps with its weight matrices rounded to that grid; its biases stay float.
//! The gradient passes the rounding as if it were the identity (the straight-through
//! estimator), so the float weights go on learning while the loss sees the rounded ones. Its
//! checkpoint holds the rounded weights: an int8 blob's weights are then exactly the
//! checkpoint's, and what is left between the two is the rounding of the activations and of
//! the biases (`w8a8`: int8 and int32).
use burn::nn::Linear;
use burn::tensor::Tensor;

/// Which weights a training forward pass computes with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WeightGrid {
    /// The float weights as they are.
    Float,
    /// The weights rounded to the int8 grid, straight-through.
    Int8,
}

impl WeightGrid {
    /// The weights of step `step` (0-based) of a run of `total_steps` whose last `int8_steps`
    /// train on the int8 grid.
    pub fn of_step(step: u64, total_steps: u64, int8_steps: u64) -> Self {
        if int8_steps > 0 && step >= total_steps.saturating_sub(int8_steps) {
            WeightGrid::Int8
        } else {
            WeightGrid::Float
        }
    }

    /// `layer` applied to `input` (`[batch, inputs]`) with these weights.
    pub fn linear(self, layer: &Linear, input: Tensor<2>) -> Tensor<2> {
        match self {
            WeightGrid::Float => layer.forward(input),
            WeightGrid::Int8 => burn::tensor::module::linear(
                input,
                straight_through_int8(layer.weight.val()),
                layer.bias.as_ref().map(|b| b.val()),
            ),
        }
    }

    /// Row-major `[outputs][inputs]` weights as a checkpoint of this phase stores them.
    pub fn stored(self, weights: Vec<f32>, inputs: usize) -> Vec<f32> {
        match self {
            WeightGrid::Float => weights,
            WeightGrid::Int8 => round_to_grid(&weights, inputs, 8),
        }
    }
}

/// True for a configuration without int8 steps, which serialises as configurations did before
/// the field existed (so their checkpoints still resume).
pub(crate) fn no_int8_steps(steps: &u64) -> bool {
    *steps == 0
}

use microvalue_model::int8_grid::{grid_levels, round_to_grid};

/// How many of the row-major weights (`inputs` wide) the int8 grid would move: 0 for a
/// checkpoint of the int8 phase.
#[cfg(test)]
pub(crate) fn off_grid(weights: &[f32], inputs: usize) -> usize {
    let grid = round_to_grid(weights, inputs, 8);
    grid.iter().zip(weights).filter(|(g, w)| g != w).count()
}

/// burn's `[inputs, outputs]` weight rounded per output channel (a column here) to the int8
/// grid in the forward pass and the identity in the backward pass. burn rounds halves to even
/// where [`round_to_grid`] rounds them away from zero; a weight exactly half-way between two
/// grid points is the only one that can differ.
fn straight_through_int8(weight: Tensor<2>) -> Tensor<2> {
    let levels = grid_levels(8);
    // A column of zeros: any positive step keeps it zero.
    let step = weight
        .clone()
        .abs()
        .max_dim(0)
        .div_scalar(levels)
        .clamp_min(f32::MIN_POSITIVE);
    let rounded = weight
        .clone()
        .div(step.clone())
        .round()
        .clamp(-levels, levels)
        .mul(step);
    weight.clone().add(rounded.sub(weight).detach())
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::LinearConfig;
    use burn::tensor::TensorData;

    #[test]
    fn the_last_steps_are_on_the_grid() {
        let phase = |step| WeightGrid::of_step(step, 100, 10);
        assert_eq!(phase(89), WeightGrid::Float);
        assert_eq!(phase(90), WeightGrid::Int8);
        assert_eq!(phase(150), WeightGrid::Int8);
        assert_eq!(WeightGrid::of_step(99, 100, 0), WeightGrid::Float);
        assert_eq!(WeightGrid::of_step(0, 100, 100), WeightGrid::Int8);
    }

    #[test]
    fn int8_rows_take_127_steps_of_their_largest_weight() {
        let rounded = round_to_grid(&[0.5, -1.0, 0.3, 0.0, 0.0, 0.0], 3, 8);
        let step = 1.0 / 127.0;
        let want = [64.0 * step, -1.0, 38.0 * step, 0.0, 0.0, 0.0];
        for (r, w) in rounded.iter().zip(want) {
            assert!((r - w).abs() < 1e-7, "{rounded:?}");
        }
        // Rounding is idempotent: a checkpoint's grid weights export unchanged.
        assert_eq!(round_to_grid(&rounded, 3, 8), rounded);
    }

    #[test]
    fn the_int8_forward_pass_uses_grid_weights_and_the_gradient_passes_through() {
        let device = crate::backend::training_device();
        device.seed(3);
        let layer = LinearConfig::new(5, 4).init(&device);
        let dense = |l: &Linear| {
            l.weight
                .val()
                .transpose()
                .into_data()
                .try_into_vec_as::<f32>()
                .unwrap()
        };
        let weights = dense(&layer);
        let input: Vec<f32> = (0..10).map(|i| (i as f32 * 0.37).sin()).collect();
        let x = || Tensor::<2>::from_data(TensorData::new(input.clone(), [2, 5]), &device);
        let out = WeightGrid::Int8.linear(&layer, x());
        let got = out.clone().into_data().try_into_vec_as::<f32>().unwrap();
        let grid = round_to_grid(&weights, 5, 8);
        let bias = layer
            .bias
            .as_ref()
            .unwrap()
            .val()
            .into_data()
            .try_into_vec_as::<f32>()
            .unwrap();
        for (r, row) in input.chunks(5).enumerate() {
            for j in 0..4 {
                let want: f32 = grid[j * 5..(j + 1) * 5]
                    .iter()
                    .zip(row)
                    .map(|(w, v)| w * v)
                    .sum::<f32>()
                    + bias[j];
                assert!((got[r * 4 + j] - want).abs() < 1e-6, "output {r},{j}");
            }
        }
        // d(sum of outputs)/dW_ij = sum over the batch of x_i, as for the float layer.
        let grads = out.sum().backward();
        let grad = layer
            .weight
            .val()
            .grad(&grads)
            .unwrap()
            .into_data()
            .try_into_vec_as::<f32>()
            .unwrap();
        for i in 0..5 {
            let want = input[i] + input[5 + i];
            for j in 0..4 {
                assert!((grad[i * 4 + j] - want).abs() < 1e-6, "gradient {i},{j}");
            }
        }
    }
}
