//! The DVF's networks in plain f32: the occupancy denoiser with its cached first-layer parts,
//! and the reward model; with their shape and what a pass costs.
use serde::{Deserialize, Serialize};

use crate::dense::DenseLayer;
use crate::dvf::dense::{self, Norm};

/// LayerNorm epsilon (burn's default), the same in training and in the f32 twin.
pub const NORM_EPSILON: f32 = 1e-5;

/// Sizes of the denoiser's hidden layers; its input and output widths come from the data
/// ([`DenoiserWidths`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct DenoiserShape {
    /// Hidden width.
    pub hidden: usize,
    /// Residual blocks.
    pub blocks: usize,
    /// Width of the sinusoidal timestep embedding (even).
    pub time_embedding: usize,
}

impl Default for DenoiserShape {
    fn default() -> Self {
        DenoiserShape {
            hidden: 48,
            blocks: 1,
            time_embedding: 16,
        }
    }
}

/// The data's widths a denoiser reads and writes: a goal-space point (`x_t` and the
/// prediction) and the condition.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct DenoiserWidths {
    /// Width of a goal-space point.
    pub goal: usize,
    /// Width of the condition.
    pub condition: usize,
}

impl DenoiserShape {
    /// Multiply-accumulates of one denoiser pass once the condition and timestep projections
    /// are cached: `W_x x_t`, the residual blocks and the output layer.
    pub fn macs_per_pass(&self, widths: DenoiserWidths) -> usize {
        widths.goal * self.hidden
            + self.blocks * 2 * self.hidden * self.hidden
            + self.hidden * widths.goal
    }

    /// Mish evaluations of one pass (two per block, one before the output).
    pub fn activations_per_pass(&self) -> usize {
        (2 * self.blocks + 1) * self.hidden
    }

    /// Multiply-accumulates of the cached condition projection (once per `(s, a)`).
    pub fn macs_per_condition(&self, widths: DenoiserWidths) -> usize {
        widths.condition * self.hidden
    }

    /// Multiply-accumulates of one DVF control step with the projections cached:
    /// `actions x samples x steps` passes, one condition projection per action and one
    /// timestep projection per sampler step.
    pub fn macs_per_control_step(
        &self,
        widths: DenoiserWidths,
        (actions, samples, steps): (usize, usize, usize),
    ) -> usize {
        actions * samples * steps * self.macs_per_pass(widths)
            + actions * self.macs_per_condition(widths)
            + steps * self.time_embedding * self.hidden
    }

    /// Mish evaluations of one DVF control step.
    pub fn activations_per_control_step(
        &self,
        actions: usize,
        samples: usize,
        steps: usize,
    ) -> usize {
        actions * samples * steps * self.activations_per_pass()
    }

    /// Number of parameters.
    pub fn parameters(&self, widths: DenoiserWidths) -> usize {
        let h = self.hidden;
        (widths.goal + 1) * h
            + self.time_embedding * h
            + widths.condition * h
            + self.blocks * (2 * h + 2 * (h * h + h))
            + 2 * h
            + (h + 1) * widths.goal
    }
}

/// The sinusoidal embedding of timestep `t`: `[sin(t w_0), .., sin(t w_{d/2-1}), cos(t w_0), ..]`
/// with `w_i = 10000^(-i / (d/2))`.
pub fn timestep_embedding(t: usize, dim: usize) -> Vec<f32> {
    let half = dim / 2;
    let freq = |i: usize| (-(10_000f64.ln()) * i as f64 / half as f64).exp();
    let sin = (0..half).map(|i| (t as f64 * freq(i)).sin() as f32);
    let cos = (0..half).map(|i| (t as f64 * freq(i)).cos() as f32);
    sin.chain(cos).collect()
}

/// The reward model `r_psi(x, g)` in plain f32.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DenseRewardModel {
    /// Layers, input first; Mish between them.
    pub layers: Vec<DenseLayer>,
}

impl DenseRewardModel {
    /// `r_psi(x, g)`, both in network units.
    pub fn reward(&self, x: &[f32], goal: &[f32]) -> f32 {
        let mut h: Vec<f32> = x.iter().chain(goal).copied().collect();
        let last = self.layers.len() - 1;
        for (i, layer) in self.layers.iter().enumerate() {
            h = layer.apply(&h);
            if i < last {
                h.iter_mut().for_each(|v| *v = dense::mish(*v));
            }
        }
        h[0]
    }
}

/// One residual block in plain f32.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DenseBlock {
    /// Pre-norm.
    pub norm: Norm,
    /// First linear layer.
    pub first: DenseLayer,
    /// Second linear layer.
    pub second: DenseLayer,
}

/// The occupancy denoiser in plain f32, with the cached first-layer parts exposed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DenseDenoiser {
    /// Sizes.
    pub shape: DenoiserShape,
    /// `W_x` and the first layer's bias `b`.
    pub x_in: DenseLayer,
    /// `W_t` (no bias).
    pub t_in: DenseLayer,
    /// `W_c` (no bias).
    pub c_in: DenseLayer,
    /// Residual blocks.
    pub blocks: Vec<DenseBlock>,
    /// Norm before the output layer.
    pub out_norm: Norm,
    /// Output layer.
    pub out: DenseLayer,
}

impl DenseDenoiser {
    /// Width of the goal-space points it denoises.
    pub fn goal_dim(&self) -> usize {
        self.out.bias.len()
    }

    /// The widths it reads and writes.
    pub fn widths(&self) -> DenoiserWidths {
        DenoiserWidths {
            goal: self.goal_dim(),
            condition: self.c_in.inputs,
        }
    }

    /// The condition part of the first layer, `W_c c + b` (computed once per `(s, a)`).
    pub fn condition_projection(&self, c: &[f32]) -> Vec<f32> {
        let mut h = self.x_in.bias.clone();
        self.c_in.accumulate(c, &mut h);
        h
    }

    /// The timestep part of the first layer, `W_t temb(t)` (computed once per sampler step).
    pub fn timestep_projection(&self, t: usize) -> Vec<f32> {
        let mut h = vec![0.0; self.shape.hidden];
        self.t_in
            .accumulate(&timestep_embedding(t, self.shape.time_embedding), &mut h);
        h
    }

    /// Predicted noise at `x_t` from the two cached projections.
    pub fn predict_noise(&self, x_t: &[f32], t_proj: &[f32], c_proj: &[f32]) -> Vec<f32> {
        let mut h: Vec<f32> = t_proj.iter().zip(c_proj).map(|(a, b)| a + b).collect();
        self.x_in.accumulate(x_t, &mut h);
        let mut scratch = vec![0.0; self.shape.hidden];
        for block in &self.blocks {
            scratch.copy_from_slice(&h);
            block.norm.apply(&mut scratch);
            scratch.iter_mut().for_each(|v| *v = dense::mish(*v));
            let mut inner = block.first.apply(&scratch);
            inner.iter_mut().for_each(|v| *v = dense::mish(*v));
            for (v, d) in h.iter_mut().zip(block.second.apply(&inner)) {
                *v += d;
            }
        }
        self.out_norm.apply(&mut h);
        h.iter_mut().for_each(|v| *v = dense::mish(*v));
        self.out.apply(&h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timestep_embedding_is_sin_then_cos() {
        let e = timestep_embedding(0, 8);
        assert_eq!(e, [0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0]);
        let e = timestep_embedding(10, 4);
        assert!((e[0] - 10f32.sin()).abs() < 1e-6 && (e[2] - 10f32.cos()).abs() < 1e-6);
        assert!((e[1] - (10.0f32 * 0.01).sin()).abs() < 1e-6);
    }
}
