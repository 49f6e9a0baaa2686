//! The occupancy denoiser `eps_theta(x_t, t, c)` and the reward model `r_psi(x, g)`: burn
//! modules that train, and plain f32 twins that sample and act.
//!
//! # Architecture
//!
//! ```text
//! h   = W_x x_t + W_t temb(t) + W_c c + b          (first layer, split three ways)
//! h   = h + W_2 mish(W_1 mish(LayerNorm(h)) + b_1) + b_2      (per residual block)
//! eps = W_o mish(LayerNorm(h)) + b_o
//! ```
//!
//! The first layer is split so that its condition part `W_c c + b` is computed once per
//! `(s, a)` and its timestep part `W_t temb(t)` once per sampler step: a DVF action choice
//! evaluates `|actions| x N x K` passes, and what is left per pass is `W_x x_t` (3 inputs), the
//! residual blocks and the output layer ([`DenoiserShape::macs_per_pass`]).
use burn::module::Module;
use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::tensor::activation::mish;
use burn::tensor::{Device, Tensor};

use crate::weight_grid::WeightGrid;
use microvalue_model::dense::DenseLayer;
use microvalue_model::dvf::dense::Norm;
use microvalue_model::dvf::networks::{
    DenoiserShape, DenoiserWidths, DenseBlock, DenseDenoiser, DenseRewardModel, NORM_EPSILON,
};

/// One pre-norm residual block.
#[derive(Module, Debug)]
pub struct ResidualBlock {
    norm: LayerNorm,
    first: Linear,
    second: Linear,
}

impl ResidualBlock {
    fn new(hidden: usize, device: &Device) -> Self {
        ResidualBlock {
            norm: LayerNormConfig::new(hidden).init(device),
            first: LinearConfig::new(hidden, hidden).init(device),
            second: LinearConfig::new(hidden, hidden).init(device),
        }
    }

    fn forward(&self, h: Tensor<2>, grid: WeightGrid) -> Tensor<2> {
        let inner = mish(grid.linear(&self.first, mish(self.norm.forward(h.clone()))));
        h + grid.linear(&self.second, inner)
    }
}

/// The trainable occupancy denoiser.
#[derive(Module, Debug)]
pub struct OccupancyDenoiser {
    x_in: Linear,
    t_in: Linear,
    c_in: Linear,
    blocks: Vec<ResidualBlock>,
    out_norm: LayerNorm,
    out: Linear,
}

impl OccupancyDenoiser {
    /// A freshly initialised denoiser (burn's default initialisation, from the device's seed).
    pub fn new(shape: &DenoiserShape, widths: DenoiserWidths, device: &Device) -> Self {
        let h = shape.hidden;
        OccupancyDenoiser {
            x_in: LinearConfig::new(widths.goal, h).init(device),
            t_in: LinearConfig::new(shape.time_embedding, h)
                .with_bias(false)
                .init(device),
            c_in: LinearConfig::new(widths.condition, h)
                .with_bias(false)
                .init(device),
            blocks: (0..shape.blocks)
                .map(|_| ResidualBlock::new(h, device))
                .collect(),
            out_norm: LayerNormConfig::new(h).init(device),
            out: LinearConfig::new(h, widths.goal).init(device),
        }
    }

    /// Predicted noise `[batch, goal]` for noisy goal-space points `x_t [batch, goal]`,
    /// timestep embeddings `temb [batch, E]` and conditions `c [batch, condition]`, with the
    /// weights of `grid`.
    pub fn forward(
        &self,
        x_t: Tensor<2>,
        temb: Tensor<2>,
        c: Tensor<2>,
        grid: WeightGrid,
    ) -> Tensor<2> {
        let mut h = grid.linear(&self.x_in, x_t)
            + grid.linear(&self.t_in, temb)
            + grid.linear(&self.c_in, c);
        for block in &self.blocks {
            h = block.forward(h, grid);
        }
        grid.linear(&self.out, mish(self.out_norm.forward(h)))
    }

    /// The f32 twin with the weights as `grid` stores them.
    pub fn to_dense(&self, shape: &DenoiserShape, grid: WeightGrid) -> DenseDenoiser {
        let affine = |layer: &Linear| affine(layer, grid);
        DenseDenoiser {
            shape: *shape,
            x_in: affine(&self.x_in),
            t_in: affine(&self.t_in),
            c_in: affine(&self.c_in),
            blocks: self
                .blocks
                .iter()
                .map(|b| DenseBlock {
                    norm: norm(&b.norm),
                    first: affine(&b.first),
                    second: affine(&b.second),
                })
                .collect(),
            out_norm: norm(&self.out_norm),
            out: affine(&self.out),
        }
    }
}

/// The reward model `r_psi(x, g)`: an MLP with Mish on `(x, g)` in network units.
#[derive(Module, Debug)]
pub struct RewardModel {
    layers: Vec<Linear>,
}

impl RewardModel {
    /// A freshly initialised reward model of `(x, g)` for goals of `goal_dim` numbers, with
    /// the given hidden widths.
    pub fn new(goal_dim: usize, hidden: &[usize], device: &Device) -> Self {
        let mut widths = vec![2 * goal_dim];
        widths.extend(hidden);
        widths.push(1);
        RewardModel {
            layers: widths
                .windows(2)
                .map(|w| LinearConfig::new(w[0], w[1]).init(device))
                .collect(),
        }
    }

    /// Predicted reward `[batch, 1]` of `[batch, 6]` inputs `(x, g)`.
    pub fn forward(&self, input: Tensor<2>) -> Tensor<2> {
        let last = self.layers.len() - 1;
        let mut h = input;
        for (i, layer) in self.layers.iter().enumerate() {
            h = layer.forward(h);
            if i < last {
                h = mish(h);
            }
        }
        h
    }

    /// The f32 twin. Always the float weights: no blob carries the reward model.
    pub fn to_dense(&self) -> DenseRewardModel {
        DenseRewardModel {
            layers: self
                .layers
                .iter()
                .map(|l| affine(l, WeightGrid::Float))
                .collect(),
        }
    }
}

fn tensor_values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .try_into_vec_as::<f32>()
        .expect("f32 tensor data")
}

fn affine(layer: &Linear, grid: WeightGrid) -> DenseLayer {
    let weight = layer.weight.val();
    // burn stores [inputs, outputs]; DenseLayer is row-major [outputs][inputs].
    let [inputs, outputs] = weight.dims();
    DenseLayer {
        inputs,
        outputs,
        weight: grid.stored(tensor_values(weight.transpose()), inputs),
        bias: layer
            .bias
            .as_ref()
            .map_or_else(|| vec![0.0; outputs], |b| tensor_values(b.val())),
    }
}

fn norm(layer: &LayerNorm) -> Norm {
    let gamma = tensor_values(layer.gamma.val());
    let beta = layer
        .beta
        .as_ref()
        .map_or_else(|| vec![0.0; gamma.len()], |b| tensor_values(b.val()));
    Norm {
        gamma,
        beta,
        epsilon: NORM_EPSILON,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::TensorData;
    use microvalue_model::dvf::networks::timestep_embedding;

    fn rows(values: Vec<f32>, cols: usize, device: &Device) -> Tensor<2> {
        let n = values.len() / cols;
        Tensor::from_data(TensorData::new(values, [n, cols]), device)
    }

    #[test]
    fn dense_twin_with_cached_projections_matches_burn() {
        let device = Device::flex();
        device.seed(11);
        let shape = DenoiserShape {
            hidden: 12,
            blocks: 2,
            time_embedding: 8,
        };
        // A planar goal (2 numbers) and a 4-D observation: 4 x 5 + 2 + 2 + 1 = 25.
        let widths = DenoiserWidths {
            goal: 2,
            condition: 25,
        };
        let (g, cw) = (widths.goal, widths.condition);
        let net = OccupancyDenoiser::new(&shape, widths, &device);
        let batch = 3;
        let x: Vec<f32> = (0..batch * g).map(|i| (i as f32 * 0.41).sin()).collect();
        let c: Vec<f32> = (0..batch * cw).map(|i| (i as f32 * 0.13).cos()).collect();
        let ts = [0usize, 49, 99];
        let temb: Vec<f32> = ts.iter().flat_map(|&t| timestep_embedding(t, 8)).collect();
        let mut outputs = Vec::new();
        // The twin of either phase computes what training computed in it.
        for grid in [WeightGrid::Float, WeightGrid::Int8] {
            let dense = net.to_dense(&shape, grid);
            let burn_out = tensor_values(net.forward(
                rows(x.clone(), g, &device),
                rows(temb.clone(), 8, &device),
                rows(c.clone(), cw, &device),
                grid,
            ));
            assert_eq!(dense.widths(), widths);
            for b in 0..batch {
                let e = dense.predict_noise(
                    &x[g * b..g * (b + 1)],
                    &dense.timestep_projection(ts[b]),
                    &dense.condition_projection(&c[cw * b..cw * (b + 1)]),
                );
                assert_eq!(e.len(), g);
                for i in 0..g {
                    // Same f32 arithmetic in another summation order.
                    assert!(
                        (e[i] - burn_out[g * b + i]).abs() < 1e-4,
                        "{grid:?}: {} vs {}",
                        e[i],
                        burn_out[g * b + i]
                    );
                }
            }
            outputs.push(burn_out);
        }
        assert_ne!(outputs[0], outputs[1], "the grid changes the network");
    }

    #[test]
    fn reward_twin_matches_burn() {
        let device = Device::flex();
        device.seed(12);
        let net = RewardModel::new(3, &[16, 16], &device);
        let input: Vec<f32> = (0..12).map(|i| (i as f32 * 0.3).sin()).collect();
        let burn_out = tensor_values(net.forward(rows(input.clone(), 6, &device)));
        let dense = net.to_dense();
        for b in 0..2 {
            let r = dense.reward(&input[6 * b..6 * b + 3], &input[6 * b + 3..6 * b + 6]);
            assert!((r - burn_out[b]).abs() < 1e-5);
        }
    }

    #[test]
    fn shape_counts_what_a_pass_costs() {
        let shape = DenoiserShape {
            hidden: 32,
            blocks: 1,
            time_embedding: 16,
        };
        let widths = DenoiserWidths {
            goal: 3,
            condition: 37,
        };
        assert_eq!(shape.macs_per_pass(widths), 3 * 32 + 2 * 32 * 32 + 32 * 3);
        let device = Device::flex();
        let net = OccupancyDenoiser::new(&shape, widths, &device);
        assert_eq!(net.num_params(), shape.parameters(widths));
    }
}
