//! Plain f32 dense layers and ReLU networks: what every trained network is outside burn, for
//! acting, export and checkpoints.
use serde::{Deserialize, Serialize};

use crate::{ModelError, Result};

/// One fully connected layer in plain f32: `y = W x + b`, `W` row-major `[outputs][inputs]`
/// (a row is one output's dot product). Every plain network of the trainer is made of these:
/// the WVFs' MLPs here, the DVF's denoiser and reward model (`dvf::denoiser`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DenseLayer {
    /// Input width.
    pub inputs: usize,
    /// Output width.
    pub outputs: usize,
    /// Weights, row-major `[outputs][inputs]`.
    pub weight: Vec<f32>,
    /// Biases, `[outputs]` (all zero for a layer trained without bias).
    pub bias: Vec<f32>,
}

impl DenseLayer {
    /// `y = W x + b`.
    pub fn apply(&self, x: &[f32]) -> Vec<f32> {
        let mut y = self.bias.clone();
        self.accumulate(x, &mut y);
        y
    }

    /// `y += W x` (no bias).
    pub fn accumulate(&self, x: &[f32], y: &mut [f32]) {
        for (row, out) in self.weight.chunks_exact(self.inputs).zip(y.iter_mut()) {
            *out += row.iter().zip(x).map(|(w, v)| w * v).sum::<f32>();
        }
    }

    /// Multiply-accumulates of one application.
    pub fn macs(&self) -> usize {
        self.inputs * self.outputs
    }

    fn forward_into(&self, x: &[f32], y: &mut Vec<f32>) {
        y.clear();
        y.extend(
            self.weight
                .chunks_exact(self.inputs)
                .zip(&self.bias)
                .map(|(row, b)| row.iter().zip(x).map(|(w, v)| w * v).sum::<f32>() + b),
        );
    }
}

/// An MLP in plain f32 (ReLU between layers, none after the last), for acting and export.
#[derive(Clone, Debug, PartialEq)]
pub struct DenseNetwork {
    /// The layers, input first.
    pub layers: Vec<DenseLayer>,
}

impl DenseNetwork {
    /// Builds a network from layers, checking that consecutive widths agree.
    pub fn new(layers: Vec<DenseLayer>) -> Result<Self> {
        if layers.is_empty() {
            return Err(ModelError::BadConfig(
                "a network needs at least one layer".into(),
            ));
        }
        for (i, layer) in layers.iter().enumerate() {
            if layer.weight.len() != layer.inputs * layer.outputs
                || layer.bias.len() != layer.outputs
            {
                return Err(ModelError::BadConfig(format!(
                    "layer {i}: {} weights and {} biases for {}x{}",
                    layer.weight.len(),
                    layer.bias.len(),
                    layer.outputs,
                    layer.inputs
                )));
            }
            if i > 0 && layers[i - 1].outputs != layer.inputs {
                return Err(ModelError::BadConfig(format!(
                    "layer {i} takes {} inputs but layer {} gives {}",
                    layer.inputs,
                    i - 1,
                    layers[i - 1].outputs
                )));
            }
        }
        Ok(DenseNetwork { layers })
    }

    /// Input width.
    pub fn inputs(&self) -> usize {
        self.layers[0].inputs
    }

    /// Output width.
    pub fn outputs(&self) -> usize {
        self.layers[self.layers.len() - 1].outputs
    }

    /// Forward pass of one input vector.
    ///
    /// # Panics
    /// If `x.len()` is not [`inputs`](Self::inputs).
    pub fn forward(&self, x: &[f32]) -> Vec<f32> {
        assert_eq!(x.len(), self.inputs(), "network input width");
        let mut current = x.to_vec();
        let mut next = Vec::new();
        let last = self.layers.len() - 1;
        for (i, layer) in self.layers.iter().enumerate() {
            layer.forward_into(&current, &mut next);
            if i < last {
                next.iter_mut().for_each(|v| *v = v.max(0.0));
            }
            std::mem::swap(&mut current, &mut next);
        }
        current
    }
}
